//! Criterion benchmarks of the location kernels: the dense column builder F(p) (and with its
//! Jacobian), the structured least squares at one state and its variable-projection normal
//! equations (what Algorithm 1 runs), one damped Gauss–Newton iteration, and a whole proposed
//! locate with a prior, at 8 + 8 and 4 + 4 antennas, K = 2 (the paper's sensing frame:
//! N_c = 10, M = 10); and `locate::locate_batch` over 8 frames for every estimator of the
//! `Method` registry.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use irslc::c64;
use irslc::echo::{self, FrameConfig};
use irslc::geometry::ArrayFrame;
use irslc::locate::als_gn::{self, GnParams};
use irslc::locate::init::{self, InitParams};
use irslc::locate::structured::{Frame, Point, Scratch};
use irslc::locate::{locate_batch, BatchParams, Frames, Method};
use irslc::steering::{steering, wavenumber};
use irslc::Cancel;
use std::f64::consts::PI;
use std::hint::black_box;

fn frame(n: usize) -> FrameConfig {
    FrameConfig {
        carrier_hz: 60e9,
        subcarrier_spacing_hz: 100e6 / 128.0,
        n_sub: 10,
        n_sym: 10,
        n_tx: n,
        n_rx: n,
        symbol_time_s: 1.28e-6,
        spacing_m: 3e8 / (2.0 * 60e9),
        c: 3e8,
        frame: ArrayFrame::default(),
    }
}

/// Steered beam a few degrees off the UE, QPSK symbols (deterministic).
fn transmit(cfg: &FrameConfig, phi_b: f64) -> Vec<c64> {
    let mut s: u64 = 12345;
    let mut x = Vec::with_capacity(cfg.x_len());
    for n in 0..cfg.n_sub {
        let kap = wavenumber(cfg.carrier_hz + cfg.freq(n), cfg.spacing_m, cfg.c);
        let w = steering(cfg.n_tx, kap, phi_b.cos());
        for _ in 0..cfg.n_sym {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let sym = c64::cis(PI / 4.0 + (s >> 62) as f64 * PI / 2.0);
            x.extend(
                w.iter()
                    .map(|wt| wt * sym * 1e-3 / (cfg.n_tx as f64).sqrt()),
            );
        }
    }
    x
}

fn scene() -> (Vec<f64>, Vec<c64>) {
    let f = ArrayFrame::default();
    let q = f.point(23.0, 65f64.to_radians());
    let b1 = f.point(31.0, 120f64.to_radians());
    let b2 = f.point(12.0, 30f64.to_radians());
    let d = q.norm();
    let l1 = d + (q - b1).norm() + b1.norm();
    let l2 = d + (q - b2).norm() + b2.norm();
    let p = vec![
        q.x,
        q.y,
        12.0,
        120f64.to_radians(),
        30f64.to_radians(),
        l1,
        l2,
    ];
    let h = [2.0 * d, l1, l2]
        .iter()
        .enumerate()
        .map(|(i, l)| c64::cis(i as f64) / (l * l))
        .collect();
    (p, h)
}

/// Deterministic complex Gaussian-like noise (sum of uniforms), standard deviation `sigma`.
fn noisy(y: &[c64], sigma: f64) -> Vec<c64> {
    let mut s: u64 = 777;
    let mut u = || {
        let mut acc = 0.0;
        for _ in 0..12 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            acc += (s >> 11) as f64 / (1u64 << 53) as f64;
        }
        acc - 6.0
    };
    y.iter()
        .map(|v| v + c64::new(u(), u()) * (sigma / 2f64.sqrt()))
        .collect()
}

fn benches(c: &mut Criterion) {
    let (p, h) = scene();
    for n in [8usize, 4] {
        let cfg = frame(n);
        let x = transmit(&cfg, 68f64.to_radians());
        let clean = echo::echo(&cfg, &x, &p, &h).unwrap();
        let y = noisy(&clean, 1e-7);
        let id = format!("{n}+{n}");
        c.bench_with_input(BenchmarkId::new("columns", &id), &n, |b, _| {
            b.iter(|| echo::columns(&cfg, black_box(&x), black_box(&p)).unwrap())
        });
        c.bench_with_input(BenchmarkId::new("columns_and_jacobian", &id), &n, |b, _| {
            b.iter(|| {
                echo::columns_and_jacobian(&cfg, black_box(&x), black_box(&p), black_box(&h))
                    .unwrap()
            })
        });
        let mut p0 = p.clone();
        p0[0] += 0.3;
        p0[5] += 0.5;
        let fr = Frame::new(&cfg, &x, &y);
        let mut ws = Scratch::new(2);
        let mut pt = Point::default();
        c.bench_with_input(BenchmarkId::new("least_squares_point", &id), &n, |b, _| {
            b.iter(|| fr.point_into(black_box(&p0), &mut pt, &mut ws))
        });
        assert!(fr.point_into(&p0, &mut pt, &mut ws));
        let np = p0.len();
        let (mut a, mut rhs) = (vec![0.0; np * np], vec![0.0; np]);
        c.bench_with_input(BenchmarkId::new("normal_equations", &id), &n, |b, _| {
            b.iter(|| fr.normal_equations_into(black_box(&pt), &mut ws, &mut a, &mut rhs))
        });
        let one = GnParams {
            max_iter: 1,
            ..GnParams::default()
        };
        c.bench_with_input(
            BenchmarkId::new("gauss_newton_iteration", &id),
            &n,
            |b, _| b.iter(|| als_gn::fit(&cfg, &x, black_box(&y), &p0, &one).unwrap()),
        );
        let ip = InitParams {
            extra_length: 110.0,
            ..InitParams::default()
        };
        let gn = GnParams {
            max_excess_length: 110.0,
            ..GnParams::default()
        };
        let prior = [p[0] + 0.7, p[1] - 0.5, p[2] + 1.5];
        c.bench_with_input(BenchmarkId::new("locate_with_prior", &id), &n, |b, _| {
            b.iter(|| {
                init::locate_proposed(&cfg, &x, black_box(&y), 2, Some(prior), &ip, &gn).unwrap()
            })
        });
        // 8 frames of the scene, each with its own beam and noise, the prior of each frame
        let (mut ys, mut xs, mut priors) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..8 {
            let xi = transmit(&cfg, (64.0 + i as f64).to_radians());
            ys.extend(noisy(&echo::echo(&cfg, &xi, &p, &h).unwrap(), 1e-7));
            xs.extend(xi);
            priors.extend(prior);
        }
        let frames = Frames {
            cfg: &cfg,
            y: &ys,
            x: &xs,
            priors: Some(&priors),
        };
        let params = BatchParams {
            n_paths: 2,
            init: Some(ip),
            ..BatchParams::default()
        };
        for m in Method::ALL {
            let name = format!("locate_batch_8/{}", m.name());
            c.bench_with_input(BenchmarkId::new(name, &id), &n, |b, _| {
                b.iter(|| locate_batch(black_box(&frames), m, &params, &Cancel::new()).unwrap())
            });
        }
    }
}

criterion_group! {
    name = kernels;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(kernels);

//! Criterion benchmarks of the location kernels: the dense column builder F(p) (and with its
//! Jacobian), the structured least squares at one state and its variable-projection normal
//! equations (what Algorithm 1 runs), one damped Gauss–Newton iteration, and a whole proposed
//! locate with a prior, at 8 + 8 and 4 + 4 antennas, K = 2 (the paper's sensing frame:
//! N_c = 10, M = 10); and `locate::locate_batch` over 8 frames for every estimator of the
//! `Method` registry.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use irslc::c64;
use irslc::echo::{self, FrameConfig};
use irslc::locate::als_gn::{self, GnParams};
use irslc::locate::init;
use irslc::locate::structured::{Frame, Point, Scratch};
use irslc::locate::{locate_batch, BatchParams, Frames, Method};
use irslc::testing::{bounded_params, paper_cfg, steered_x, two_building_scene, Lcg};
use irslc::Cancel;
use std::hint::black_box;

/// Steered beam a few degrees off the UE, QPSK symbols (deterministic), amplitude 1e-3.
fn transmit(cfg: &FrameConfig, phi_b: f64) -> Vec<c64> {
    steered_x(cfg, phi_b, 12345, 1e-3)
}

/// Deterministic complex Gaussian-like noise (sum of uniforms), standard deviation `sigma`.
fn noisy(y: &[c64], sigma: f64) -> Vec<c64> {
    let mut r = Lcg(777);
    let mut u = || (0..12).map(|_| r.uniform()).sum::<f64>() - 6.0;
    y.iter()
        .map(|v| v + c64::new(u(), u()) * (sigma / 2f64.sqrt()))
        .collect()
}

fn benches(c: &mut Criterion) {
    let (p, h) = two_building_scene();
    for n in [8usize, 4] {
        let cfg = paper_cfg(n, n);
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
        let (ip, gn) = bounded_params();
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
        let frames = Frames::new(&cfg, &ys, &xs, Some(&priors));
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

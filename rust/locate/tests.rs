//! The shared test suite of the subspace estimators (MUSIC and ESPRIT, docs/model.md §4):
//! exactness on noise-free single paths, separated and restricted multi-path scenes, finite
//! output on noise, and the argument checks.
use super::*;
use crate::c64;
use crate::echo::{echo, FrameConfig};
use crate::geometry::ArrayFrame;
use crate::testing::{beam_x, noise, paper_cfg, test_x, Lcg};

const METHODS: [(&str, &Baseline); 2] = [("music", &MUSIC), ("esprit", &ESPRIT)];

/// Each method's estimate of one frame (y, x) with `n_paths_total` paths.
fn estimates(
    cfg: &FrameConfig,
    y: &[c64],
    x: &[c64],
    n_paths_total: usize,
    params: &SubspaceParams,
) -> Vec<(&'static str, SubspaceEstimate)> {
    let est = |b: &Baseline| b.estimate(cfg, y, x, n_paths_total, params).unwrap();
    METHODS.iter().map(|(n, b)| (*n, est(b))).collect()
}

fn pos_err(est: &SubspaceEstimate, q: nalgebra::Vector2<f64>) -> f64 {
    ((est.position[0] - q.x).powi(2) + (est.position[1] - q.y).powi(2)).sqrt()
}

#[test]
fn single_noise_free_path_is_exact() {
    for (nt, nr) in [(8, 8), (4, 4)] {
        let cfg = paper_cfg(nt, nr);
        for (i, &(range, deg)) in [
            (5.0, 10.0),
            (12.3, 35.0),
            (27.0, 62.0),
            (50.0, 90.0),
            (33.3, 121.0),
            (18.0, 170.0),
            (44.0, 148.0),
        ]
        .iter()
        .enumerate()
        {
            let phi = f64::to_radians(deg);
            let x = beam_x(&cfg, phi + if i % 2 == 0 { 0.05 } else { -0.06 }, i as u64);
            let q = ArrayFrame::default().point(range, phi);
            let v = 12.5 - 3.0 * i as f64;
            let y = echo(&cfg, &x, &[q.x, q.y, v], &[c64::new(1e-3, -2e-3)]).unwrap();
            for (name, est) in estimates(&cfg, &y, &x, 1, &SubspaceParams::default()) {
                let e = pos_err(&est, q);
                println!("{name} {nt}+{nr} d={range} deg={deg}: pos err {e:.3e}, speed err {:.3e}, gain {:?}", est.speed - v, est.gains);
                assert!(
                    e <= 1e-6,
                    "{name} {nt}+{nr} range {range} angle {deg}: error {e}"
                );
                assert!(
                    (est.speed - v).abs() <= 1e-6,
                    "{name}: speed {} vs {v}",
                    est.speed
                );
            }
        }
    }
}

/// A docs/model.md §2 scene with K buildings: (state p, gains h, UE position, beam direction).
fn scene(
    cfg: &FrameConfig,
    k: usize,
    rng: &mut Lcg,
) -> (Vec<f64>, Vec<c64>, nalgebra::Vector2<f64>, f64) {
    let q = rng.point();
    let v = 20.0 * rng.open();
    let d0 = q.norm();
    let fd = cfg.doppler(v);
    let mut th = Vec::new();
    let mut len = Vec::new();
    let mut h = vec![
        c64::cis(2.0 * std::f64::consts::PI * (rng.open() + fd * 2.0 * d0 / cfg.c))
            / (2.0 * d0).powi(2),
    ];
    while th.len() < k {
        let b = rng.point();
        if (b - q).norm() < 1.0 {
            continue;
        }
        let l = d0 + (b - q).norm() + b.norm();
        th.push((b.x / b.norm()).acos());
        len.push(l);
        h.push(c64::cis(2.0 * std::f64::consts::PI * (rng.open() + fd * l / cfg.c)) / (l * l));
    }
    let mut p = vec![q.x, q.y, v];
    p.extend(th);
    p.extend(len);
    let phi = (q.x / d0).acos();
    let off = f64::to_radians(2.0 + 3.0 * rng.open()) * if rng.open() < 0.5 { -1.0 } else { 1.0 };
    (p, h, q, phi + off)
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Statistics over random K = 2 scenes; `snr_db` = None for noise-free, else the per-element
/// SNR of the DR component.
fn stats(nt: usize, nr: usize, snr_db: Option<f64>, trials: usize, params: &SubspaceParams) {
    let cfg = paper_cfg(nt, nr);
    for (name, method) in METHODS {
        let mut rng = Lcg(42);
        let mut errs = Vec::new();
        let mut verr = Vec::new();
        for t in 0..trials {
            let (p, h, q, phi_b) = scene(&cfg, 2, &mut rng);
            let x = beam_x(&cfg, phi_b, t as u64);
            let mut y = echo(&cfg, &x, &p, &h).unwrap();
            if let Some(snr) = snr_db {
                let dr = echo(&cfg, &x, &p[..3], &h[..1]).unwrap();
                let pw = dr.iter().map(|v| v.norm_sqr()).sum::<f64>() / dr.len() as f64;
                let sigma = (pw / 10f64.powf(snr / 10.0)).sqrt();
                let nz = noise(y.len(), sigma, 1000 + t as u64);
                for (yv, nv) in y.iter_mut().zip(nz) {
                    *yv += nv;
                }
            }
            let est = method.estimate(&cfg, &y, &x, 3, params).unwrap();
            assert!(est.position.iter().all(|v| v.is_finite()) && est.speed.is_finite());
            errs.push(pos_err(&est, q));
            verr.push((est.speed - p[2]).abs());
        }
        let n = errs.len() as f64;
        let under = |tol: f64| errs.iter().filter(|&&e| e < tol).count() as f64 / n;
        let (u1, u2, u3) = (under(1e-3), under(0.1), under(1.0));
        println!(
            "{name} {nt}+{nr} snr {snr_db:?}: median {:.3e} m, p90 {:.3e} m, <1mm {:.2}, <0.1m {:.2}, <1m {:.2}; speed median {:.3e}, p90 {:.3e} m/s",
            percentile(&mut errs, 0.5),
            percentile(&mut errs, 0.9),
            u1,
            u2,
            u3,
            percentile(&mut verr, 0.5),
            percentile(&mut verr, 0.9)
        );
    }
}

#[test]
#[ignore = "statistics; run with --ignored --nocapture"]
fn k2_statistics() {
    let params = SubspaceParams::default();
    for (nt, nr) in [(8, 8), (4, 4)] {
        stats(nt, nr, None, 200, &params);
        stats(nt, nr, Some(20.0), 200, &params);
        stats(nt, nr, Some(0.0), 200, &params);
    }
}

/// UE at 20 m, 50° (DR path 40 m) and two buildings well apart in delay and angle: (p, h, Q).
fn separated_scene() -> (Vec<f64>, Vec<c64>, nalgebra::Vector2<f64>) {
    let q = ArrayFrame::default().point(20.0, f64::to_radians(50.0));
    let p = vec![
        q.x,
        q.y,
        7.5,
        f64::to_radians(100.0),
        f64::to_radians(140.0),
        95.0,
        150.0,
    ];
    let h = vec![
        c64::cis(0.3) / 1600.0,
        c64::cis(2.1) / (95.0f64 * 95.0),
        c64::cis(-1.2) / (150.0f64 * 150.0),
    ];
    (p, h, q)
}

/// The separated scene's state p, UE position Q, transmit block x (a beam at `beam_deg`,
/// `seed`) and noise-free echo y.
fn separated_echo(
    cfg: &FrameConfig,
    beam_deg: f64,
    seed: u64,
) -> (Vec<f64>, nalgebra::Vector2<f64>, Vec<c64>, Vec<c64>) {
    let (p, h, q) = separated_scene();
    let x = beam_x(cfg, f64::to_radians(beam_deg), seed);
    let y = echo(cfg, &x, &p, &h).unwrap();
    (p, q, x, y)
}

#[test]
fn two_separated_noise_free_paths() {
    for (nt, nr) in [(8, 8), (4, 4)] {
        let cfg = paper_cfg(nt, nr);
        let (p, q, x, y) = separated_echo(&cfg, 53.0, 5);
        for (name, est) in estimates(&cfg, &y, &x, 3, &SubspaceParams::default()) {
            let e = pos_err(&est, q);
            println!(
                "{name} {nt}+{nr}: position error {e:.3e} m, speed error {:.3e} m/s, paths {:?}",
                est.speed - p[2],
                est.paths
            );
            assert!(e < 1e-2, "{name} {nt}+{nr}: {e}");
            assert!((est.speed - p[2]).abs() < 1e-6);
            assert_eq!(est.paths.len(), 3);
            assert_eq!(est.gains.len(), 3);
            for (k, (len, th)) in est.paths.iter().enumerate() {
                let (l_true, th_true) = if k == 0 {
                    (40.0, f64::to_radians(50.0))
                } else {
                    (p[4 + k], p[2 + k])
                };
                assert!(
                    (len - l_true).abs() < 2e-2 && (th - th_true).abs() < 1e-3,
                    "{name} path {k}: {len} {th}"
                );
            }
        }
    }
}

#[test]
fn single_path_with_a_general_transmit_block() {
    // Random QPSK per element (not of the form w_n s_{n,m}): still exact.
    let cfg = paper_cfg(8, 8);
    let x = test_x(&cfg, 11);
    let q = ArrayFrame::default().point(31.0, f64::to_radians(73.0));
    let y = echo(&cfg, &x, &[q.x, q.y, -4.0], &[c64::new(3e-4, 1e-4)]).unwrap();
    for (name, est) in estimates(&cfg, &y, &x, 1, &SubspaceParams::default()) {
        let e = pos_err(&est, q);
        println!(
            "{name}: position error {e:.3e} m, speed error {:.3e}",
            est.speed + 4.0
        );
        assert!(e < 1e-6, "{name}: {e}");
    }
}

#[test]
fn noisy_and_pure_noise_frames_give_finite_output() {
    let cfg = paper_cfg(8, 8);
    let (p, q, x, clean) = separated_echo(&cfg, 47.0, 8);
    let pw = clean.iter().map(|v| v.norm_sqr()).sum::<f64>() / clean.len() as f64;
    let nz = noise(clean.len(), pw.sqrt() * 0.3, 77);
    let noisy: Vec<c64> = clean.iter().zip(&nz).map(|(a, b)| a + b).collect();
    let zeros = vec![c64::new(0.0, 0.0); clean.len()];
    for (name, method) in METHODS {
        for (what, y) in [("noisy", &noisy), ("pure noise", &nz), ("zeros", &zeros)] {
            for k1 in [1, 3] {
                let est = method
                    .estimate(&cfg, y, &x, k1, &SubspaceParams::default())
                    .unwrap();
                let finite = est
                    .position
                    .iter()
                    .chain([est.speed, est.aoa, est.tau0].iter())
                    .all(|v| v.is_finite())
                    && est
                        .paths
                        .iter()
                        .all(|(a, b)| a.is_finite() && b.is_finite())
                    && est
                        .gains
                        .iter()
                        .all(|g| g.re.is_finite() && g.im.is_finite());
                assert!(finite, "{name} {what}: {est:?}");
                if what == "noisy" && k1 == 3 {
                    println!("{name} noisy (SNR ≈ 10 dB per element): position error {:.3e} m, speed error {:.3e} m/s", pos_err(&est, q), est.speed - p[2]);
                }
            }
        }
    }
}

#[test]
fn bad_inputs_name_the_argument() {
    let cfg = paper_cfg(4, 4);
    let x = beam_x(&cfg, 1.0, 1);
    let q = ArrayFrame::default().point(20.0, 1.0);
    let y = echo(&cfg, &x, &[q.x, q.y, 0.0], &[c64::new(1.0, 0.0)]).unwrap();
    let ok = SubspaceParams::default();
    let mut nan_y = y.clone();
    nan_y[5] = c64::new(f64::NAN, 0.0);
    let mut inf_x = x.clone();
    inf_x[3] = c64::new(0.0, f64::INFINITY);
    let zero_x = vec![c64::new(0.0, 0.0); x.len()];
    let mut one_rx = cfg.clone();
    one_rx.n_rx = 1;
    let mut bad_c = cfg.clone();
    bad_c.c = f64::NAN;
    for (name, method) in METHODS {
        let arg = |cfg: &FrameConfig, y: &[c64], x: &[c64], k1: usize, p: &SubspaceParams| {
            method.estimate(cfg, y, x, k1, p).unwrap_err().argument()
        };
        assert_eq!(arg(&cfg, &y[1..], &x, 1, &ok), "y", "{name}");
        assert_eq!(arg(&cfg, &nan_y, &x, 1, &ok), "y");
        assert_eq!(arg(&cfg, &y, &x[1..], 1, &ok), "x");
        assert_eq!(arg(&cfg, &y, &inf_x, 1, &ok), "x");
        assert_eq!(arg(&cfg, &y, &zero_x, 1, &ok), "x");
        assert_eq!(arg(&cfg, &y, &x, 0, &ok), "n_paths_total");
        assert_eq!(arg(&cfg, &y, &x, 40, &ok), "n_paths_total");
        assert_eq!(
            arg(&one_rx, &y[..cfg.n_sub * cfg.n_sym], &x, 1, &ok),
            "n_rx"
        );
        assert_eq!(arg(&bad_c, &y, &x, 1, &ok), "c");
        let with = |f: &dyn Fn(&mut SubspaceParams)| {
            let mut p = SubspaceParams::default();
            f(&mut p);
            p
        };
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.subarray_sub = Some(1))),
            "subarray_sub"
        );
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.subarray_rx = Some(5))),
            "subarray_rx"
        );
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.grid_path = 2)),
            "grid_path"
        );
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.grid_angle = 0)),
            "grid_angle"
        );
        assert_eq!(arg(&cfg, &y, &x, 1, &with(&|p| p.passes = 0)), "passes");
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.guard = f64::NAN)),
            "guard"
        );
        assert_eq!(
            arg(&cfg, &y, &x, 1, &with(&|p| p.dr_power_ratio = 2.0)),
            "dr_power_ratio"
        );
        assert_eq!(
            arg(
                &cfg,
                &y,
                &x,
                1,
                &with(&|p| p.path_range_m = Some((50.0, 10.0)))
            ),
            "path_range_m"
        );
        assert_eq!(
            arg(
                &cfg,
                &y,
                &x,
                1,
                &with(&|p| p.path_range_m = Some((0.0, f64::INFINITY)))
            ),
            "path_range_m"
        );
    }
    // ESPRIT needs twice the paths in each shifted selection.
    let small = SubspaceParams {
        subarray_sub: Some(2),
        subarray_rx: Some(2),
        ..SubspaceParams::default()
    };
    assert_eq!(
        ESPRIT
            .estimate(&cfg, &y, &x, 2, &small)
            .unwrap_err()
            .argument(),
        "n_paths_total"
    );
    assert!(MUSIC.estimate(&cfg, &y, &x, 2, &small).is_ok());
}

#[test]
fn a_restricted_path_range_is_respected() {
    let cfg = paper_cfg(8, 8);
    let (_, q, x, y) = separated_echo(&cfg, 53.0, 5);
    let params = SubspaceParams {
        path_range_m: Some((10.0, 200.0)),
        ..SubspaceParams::default()
    };
    for (name, est) in estimates(&cfg, &y, &x, 3, &params) {
        assert!(pos_err(&est, q) < 1e-2, "{name}");
        assert!(
            est.paths
                .iter()
                .all(|(l, _)| (10.0..200.0 + 1.0).contains(l)),
            "{name}: {:?}",
            est.paths
        );
    }
}

#[test]
fn single_path_with_the_paper_beam_and_a_moved_array() {
    // The paper's fixed beam (1/√N_T) e^{−jπt}, s ≡ 1, and an array off the origin, turned.
    let mut cfg = paper_cfg(8, 8);
    cfg.frame = ArrayFrame::new([3.0, -1.0], [0.6, 0.8]);
    let w: Vec<c64> = (0..cfg.n_tx)
        .map(|t| c64::cis(-std::f64::consts::PI * t as f64) / (cfg.n_tx as f64).sqrt())
        .collect();
    let x: Vec<c64> = (0..cfg.n_sub * cfg.n_sym).flat_map(|_| w.clone()).collect();
    for deg in [25.0, 75.0, 140.0] {
        let q = cfg.frame.point(23.0, f64::to_radians(deg));
        let y = echo(&cfg, &x, &[q.x, q.y, 5.0], &[c64::new(2e-3, 1e-3)]).unwrap();
        for (name, est) in estimates(&cfg, &y, &x, 1, &SubspaceParams::default()) {
            assert!(
                pos_err(&est, q) < 1e-6 && (est.speed - 5.0).abs() < 1e-6,
                "{name} {deg}: {est:?}"
            );
        }
    }
}

#[test]
fn one_symbol_frames_report_zero_speed() {
    let mut cfg = paper_cfg(4, 4);
    cfg.n_sym = 1;
    let q = ArrayFrame::default().point(14.0, 1.2);
    let x = beam_x(&cfg, 1.25, 3);
    let y = echo(&cfg, &x, &[q.x, q.y, 9.0], &[c64::new(0.0, 1e-3)]).unwrap();
    for (name, est) in estimates(&cfg, &y, &x, 1, &SubspaceParams::default()) {
        assert!(
            pos_err(&est, q) < 1e-6 && est.speed == 0.0,
            "{name}: {est:?}"
        );
    }
}

//! Location estimators (docs/model.md §4): Algorithm 1 ([`als_gn`], with its initialiser [`init`]) and
//! the subspace baselines of the paper's Fig. 3:
//! 2-D MUSIC ([`music()`]) and 2-D TLS-ESPRIT ([`esprit()`]) over (delay, angle), both on the same
//! 2-D (subcarrier × antenna) forward–backward smoothed covariance of the de-modulated echo; the
//! shared pre- and post-processing (transmit-modulation removal, smoothing, the exact map from
//! the fitted harmonics to path lengths and angles, DR choice, Doppler, gains) is in
//! [`subspace`].
//!
//! What they report: position from the DR's `(c τ̂_0, θ̂_0)` (eq. 37), speed from the phase
//! progression of the DR's per-symbol gain across the `M` symbols (lag-one correlation), the
//! path list (DR first) and the least-squares gains of the full model at that estimate.
//!
//! Measured (paper preset, steered beam 2–5° off the UE, 200 scenes drawn as in docs/model.md §2 with
//! K = 2, SNR = per-element SNR of the DR component; position error):
//!
//! | case | MUSIC median / p90 | ESPRIT median / p90 |
//! |---|---|---|
//! | K = 0, noise-free, 8+8 and 4+4 | ≤ 6e-12 m | ≤ 6e-12 m |
//! | K = 2, noise-free, 8+8 | 9.7e-5 / 2.3e-3 m | 8.3e-5 / 2.5e-3 m |
//! | K = 2, noise-free, 4+4 | 2.8e-4 / 4.0e-3 m | 2.7e-4 / 4.9e-3 m |
//! | K = 2, 20 dB, 8+8 | 0.045 / 0.19 m | 0.047 / 0.30 m |
//! | K = 2, 20 dB, 4+4 | 0.11 / 1.1 m | 0.12 / 1.0 m |
//! | K = 2, 0 dB, 8+8 | 0.49 / 2.5 m | 0.51 / 2.3 m |
//! | K = 2, 0 dB, 4+4 | 1.2 / 7.0 m | 1.3 / 8.7 m |
//!
//! With K ≥ 1 they are not exact even noise-free: the wideband cross term (κ_n grows with n)
//! only cancels exactly for one path, and a building within a few metres of the UE makes an IDR
//! path nearly identical to the DR (the residual 1 % of noise-free errors above 0.1 m).
pub mod als_gn;
pub mod batch;
pub mod esprit;
pub mod init;
pub mod music;
pub mod structured;
pub mod subspace;
pub mod verdict;

use crate::c64;
use crate::echo::FrameConfig;
use crate::error::CoreError;

/// Algorithm 1 ([`init::locate_proposed`]) with the honest output of [`verdict`]
/// (docs/model.md §4, *Honest output*): the echo and the transmit block are rescaled by powers
/// of two when far from unit magnitude (ĥ and the cost are returned in the caller's units; a
/// cost beyond f64 is inf and the fit is then not `converged`), and the fit is `converged` only
/// if it converged, the target is detected (`noise_variance` None: only a zero echo fails) and
/// its position is identifiable. Returns (fit, converged, reason).
#[allow(clippy::too_many_arguments)]
pub fn locate_proposed(
    cfg: &FrameConfig,
    x: &[c64],
    y: &[c64],
    k: usize,
    prior: Option<[f64; 3]>,
    ip: &init::InitParams,
    gn: &als_gn::GnParams,
    noise_variance: Option<f64>,
) -> Result<(als_gn::Fit, bool, String), CoreError> {
    if let Some(v) = noise_variance {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CoreError::invalid(
                "noise_variance",
                format!("must be finite and >= 0, got {v}"),
            ));
        }
    }
    let (y_s, sy) = verdict::rescaled(y);
    let (x_s, sx) = verdict::rescaled(x);
    let mut fit = init::locate_proposed(cfg, &x_s, &y_s, k, prior, ip, gn)?;
    let energy: f64 = y_s.iter().map(|v| v.norm_sqr()).sum();
    let e = verdict::FitEnergy {
        energy,
        cost: fit.cost,
        scale: sy,
    };
    let mut verdict = verdict::judge(
        cfg,
        &x_s,
        verdict::detection_threshold(cfg.rows(), k + 1, k + 1, verdict::DETECTION_PFA),
        &e,
        noise_variance,
        [0, 1, 2].map(|i| fit.p.get(i).copied().unwrap_or(0.0)),
        fit.h.first().copied().unwrap_or_default(),
        (fit.reason.converged(), fit.reason.as_str()),
    );
    if sy != 1.0 || sx != 1.0 {
        let ratio = if sy == 0.0 { 0.0 } else { sy / sx };
        fit.h.iter_mut().for_each(|h| *h *= ratio);
        fit.cost *= sy * sy;
        if !fit.cost.is_finite() && verdict.0 {
            verdict = (
                false,
                "the cost ‖y − F ĥ‖² overflows f64 at this echo's magnitude (the estimate is \
                 kept; scale the echo down)"
                    .into(),
            );
        }
    }
    Ok((fit, verdict.0, verdict.1))
}

pub use batch::{locate_batch, BatchParams, Estimates, Frames, Method};
pub use esprit::esprit;
pub use music::music;
pub use subspace::{SubspaceEstimate, SubspaceParams};

#[cfg(test)]
mod tests {
    use super::subspace::tests::{beam_x, noise};
    use super::*;
    use crate::c64;
    use crate::echo::tests::paper_cfg;
    use crate::echo::{echo, FrameConfig};
    use crate::error::CoreError;
    use crate::geometry::ArrayFrame;

    type Method = fn(
        &FrameConfig,
        &[c64],
        &[c64],
        usize,
        &SubspaceParams,
    ) -> Result<SubspaceEstimate, CoreError>;
    const METHODS: [(&str, Method); 2] = [("music", music), ("esprit", esprit)];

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
                for (name, method) in METHODS {
                    let est = method(&cfg, &y, &x, 1, &SubspaceParams::default()).unwrap();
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

    /// A deterministic uniform generator.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        /// A point uniform by area in the half-annulus [5, 50] m, angle in [10°, 170°].
        fn point(&mut self) -> nalgebra::Vector2<f64> {
            let d = (25.0 + self.next() * (2500.0 - 25.0)).sqrt();
            let a = f64::to_radians(10.0 + 160.0 * self.next());
            ArrayFrame::default().point(d, a)
        }
    }

    /// A docs/model.md §2 scene with K buildings: (state p, gains h, UE position, beam direction).
    fn scene(
        cfg: &FrameConfig,
        k: usize,
        rng: &mut Lcg,
    ) -> (Vec<f64>, Vec<c64>, nalgebra::Vector2<f64>, f64) {
        let q = rng.point();
        let v = 20.0 * rng.next();
        let d0 = q.norm();
        let fd = cfg.doppler(v);
        let mut th = Vec::new();
        let mut len = Vec::new();
        let mut h = vec![
            c64::cis(2.0 * std::f64::consts::PI * (rng.next() + fd * 2.0 * d0 / cfg.c))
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
            h.push(c64::cis(2.0 * std::f64::consts::PI * (rng.next() + fd * l / cfg.c)) / (l * l));
        }
        let mut p = vec![q.x, q.y, v];
        p.extend(th);
        p.extend(len);
        let phi = (q.x / d0).acos();
        let off =
            f64::to_radians(2.0 + 3.0 * rng.next()) * if rng.next() < 0.5 { -1.0 } else { 1.0 };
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
                let est = method(&cfg, &y, &x, 3, params).unwrap();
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

    /// UE at 20 m, 50° (DR path 40 m) and two buildings well apart in delay and angle.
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

    #[test]
    fn two_separated_noise_free_paths() {
        for (nt, nr) in [(8, 8), (4, 4)] {
            let cfg = paper_cfg(nt, nr);
            let (p, h, q) = separated_scene();
            let x = beam_x(&cfg, f64::to_radians(53.0), 5);
            let y = echo(&cfg, &x, &p, &h).unwrap();
            for (name, method) in METHODS {
                let est = method(&cfg, &y, &x, 3, &SubspaceParams::default()).unwrap();
                let e = pos_err(&est, q);
                println!("{name} {nt}+{nr}: position error {e:.3e} m, speed error {:.3e} m/s, paths {:?}", est.speed - p[2], est.paths);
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
        let x = crate::echo::tests::test_x(&cfg, 11);
        let q = ArrayFrame::default().point(31.0, f64::to_radians(73.0));
        let y = echo(&cfg, &x, &[q.x, q.y, -4.0], &[c64::new(3e-4, 1e-4)]).unwrap();
        for (name, method) in METHODS {
            let est = method(&cfg, &y, &x, 1, &SubspaceParams::default()).unwrap();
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
        let (p, h, q) = separated_scene();
        let x = beam_x(&cfg, f64::to_radians(47.0), 8);
        let clean = echo(&cfg, &x, &p, &h).unwrap();
        let pw = clean.iter().map(|v| v.norm_sqr()).sum::<f64>() / clean.len() as f64;
        let nz = noise(clean.len(), pw.sqrt() * 0.3, 77);
        let noisy: Vec<c64> = clean.iter().zip(&nz).map(|(a, b)| a + b).collect();
        let zeros = vec![c64::new(0.0, 0.0); clean.len()];
        for (name, method) in METHODS {
            for (what, y) in [("noisy", &noisy), ("pure noise", &nz), ("zeros", &zeros)] {
                for k1 in [1, 3] {
                    let est = method(&cfg, y, &x, k1, &SubspaceParams::default()).unwrap();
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
                method(cfg, y, x, k1, p).unwrap_err().argument()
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
            esprit(&cfg, &y, &x, 2, &small).unwrap_err().argument(),
            "n_paths_total"
        );
        assert!(music(&cfg, &y, &x, 2, &small).is_ok());
    }

    #[test]
    fn a_restricted_path_range_is_respected() {
        let cfg = paper_cfg(8, 8);
        let (p, h, q) = separated_scene();
        let x = beam_x(&cfg, f64::to_radians(53.0), 5);
        let y = echo(&cfg, &x, &p, &h).unwrap();
        let params = SubspaceParams {
            path_range_m: Some((10.0, 200.0)),
            ..SubspaceParams::default()
        };
        for (name, method) in METHODS {
            let est = method(&cfg, &y, &x, 3, &params).unwrap();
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
            for (name, method) in METHODS {
                let est = method(&cfg, &y, &x, 1, &SubspaceParams::default()).unwrap();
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
        for (name, method) in METHODS {
            let est = method(&cfg, &y, &x, 1, &SubspaceParams::default()).unwrap();
            assert!(
                pos_err(&est, q) < 1e-6 && est.speed == 0.0,
                "{name}: {est:?}"
            );
        }
    }

    #[test]
    #[ignore = "timing; run with --release --ignored --nocapture"]
    fn timing_8_plus_8() {
        let cfg = paper_cfg(8, 8);
        let (p, h, _) = separated_scene();
        let x = beam_x(&cfg, f64::to_radians(53.0), 5);
        let y = echo(&cfg, &x, &p, &h).unwrap();
        for (name, method) in METHODS {
            for k1 in [1, 3] {
                let reps = 50;
                let t0 = std::time::Instant::now();
                for _ in 0..reps {
                    std::hint::black_box(
                        method(&cfg, &y, &x, k1, &SubspaceParams::default()).unwrap(),
                    );
                }
                println!(
                    "{name} 8+8 n_paths_total = {k1}: {:.3} ms per call",
                    t0.elapsed().as_secs_f64() * 1e3 / reps as f64
                );
            }
        }
    }
}

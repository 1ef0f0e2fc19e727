//! Honest output of the three estimators (docs/model.md §4, *Honest output*): the echo is
//! rescaled when its magnitude is far from 1, a target must be *detected* (a GLRT on the
//! energy the fitted model explains), and the position must be *identifiable* at the estimate
//! (the Fisher information of the DR is non-singular). `converged` is reported only when the
//! fit converged and both hold; otherwise the reason says which failed.
use crate::bound;
use crate::c64;
use crate::echo::FrameConfig;
use faer::Side;
use std::borrow::Cow;

/// Design false-alarm probability of the detection test (a pure-noise frame passing as a
/// target), through the union bound of [`detection_threshold`].
pub const DETECTION_PFA: f64 = 1e-3;

/// The DR's equilibrated Fisher information is singular below this eigenvalue ratio.
pub const FIM_RANK_TOL: f64 = 1e-10;

/// Magnitudes (largest real or imaginary part) in `[2^-SAFE_EXP, 2^SAFE_EXP]` are used as
/// they are; outside, the array is scaled by a power of two to a largest part in [0.5, 1).
/// Powers of two scale exactly, and values inside the window are untouched, so results on
/// ordinary data do not change by a bit.
const SAFE_EXP: i32 = 200;

/// `v` scaled into the safe window and the factor `s` with `v = s · scaled`; an all-zero `v`
/// is returned as is with `s = 0`.
pub fn rescaled(v: &[c64]) -> (Cow<'_, [c64]>, f64) {
    let m = v
        .iter()
        .fold(0.0f64, |a, z| a.max(z.re.abs()).max(z.im.abs()));
    if m == 0.0 {
        return (Cow::Borrowed(v), 0.0);
    }
    let lo = 2f64.powi(-SAFE_EXP);
    let hi = 2f64.powi(SAFE_EXP);
    if (lo..=hi).contains(&m) {
        return (Cow::Borrowed(v), 1.0);
    }
    // m = f · 2^e with f in [0.5, 1); log2 is exact enough to pick e up to one (fixed below)
    let mut e = m.log2().floor() as i32 + 1;
    let pow = |e: i32| {
        // 2^e for |e| up to 1100 without overflow/underflow of the intermediate
        let half = 2f64.powi(e / 2);
        (half, 2f64.powi(e - e / 2))
    };
    let scaled_max = |e: i32| {
        let (a, b) = pow(-e);
        m * a * b
    };
    while scaled_max(e) >= 1.0 {
        e += 1;
    }
    while scaled_max(e) < 0.5 {
        e -= 1;
    }
    let (a, b) = pow(-e);
    let (sa, sb) = pow(e);
    let out = v.iter().map(|z| z * a * b).collect();
    (Cow::Owned(out), sa * sb)
}

/// ln of the upper tail of Gamma(d, 1): ln P(G > g) = −g + ln Σ_{i<d} g^i / i!.
fn ln_gamma_tail(d: usize, g: f64) -> f64 {
    let (mut term, mut sum) = (1.0f64, 1.0f64);
    for i in 1..d {
        term *= g / i as f64;
        sum += term;
    }
    -g + sum.ln()
}

/// The GLRT threshold γ on T = (explained energy)/σ²: the smallest γ with
/// `cells`^`paths` · P(Gamma(`dof`, 1) > γ) ≤ `pfa`. For one fixed set of paths whose model is
/// linear in `dof` complex gains, 2T ~ χ²_{2 dof} under noise alone; the fit maximises T over the
/// paths, each in one of about `cells` resolution cells, hence the union bound over
/// `cells`^`paths` models. Algorithm 1: cells = N_c M N_R (delay × angle × Doppler),
/// dof = K + 1; the baselines (per-symbol gains): cells = N_c N_R, dof = (K + 1) M.
pub fn detection_threshold(cells: usize, paths: usize, dof: usize, pfa: f64) -> f64 {
    let target = pfa.ln() - paths as f64 * (cells.max(1) as f64).ln();
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while ln_gamma_tail(dof, hi) > target {
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if ln_gamma_tail(dof, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The energies of a fit, of the echo scaled by `scale` (y = scale · y_s): ‖y_s‖² and the
/// residual ‖y_s − F ĥ_s‖².
#[derive(Debug, Clone, Copy)]
pub struct FitEnergy {
    pub energy: f64,
    pub cost: f64,
    pub scale: f64,
}

/// The detection statistic T = (‖y‖² − ‖y − F ĥ‖²)/σ² (+inf when σ² = 0 and the model explains
/// anything; 0 for a zero echo).
pub fn statistic(e: &FitEnergy, noise_var: f64) -> f64 {
    let explained = (e.energy - e.cost).max(0.0);
    if explained == 0.0 || e.scale == 0.0 {
        return 0.0;
    }
    if noise_var == 0.0 {
        return f64::INFINITY;
    }
    // in logs: scale² and σ² may be far outside the range of f64 products
    (explained.ln() + 2.0 * e.scale.ln() - noise_var.ln()).exp()
}

/// Whether the DR alone fixes the position at (Q̂, v̂, ĥ_0): the Fisher information over
/// (x_UE, y_UE, v_UE, Re h_0, Im h_0), equilibrated to a unit diagonal, has its smallest
/// eigenvalue above [`FIM_RANK_TOL`] × the largest. With one transmit and one receive antenna the
/// DR depends on Q_UE only through its range, and this fails.
pub fn dr_identifiable(cfg: &FrameConfig, x: &[c64], q_v: [f64; 3], h0: c64) -> bool {
    if !(h0.re.is_finite() && h0.im.is_finite()) || h0.norm_sqr() == 0.0 {
        return false;
    }
    // unit |h_0|: the rank does not depend on the gain's size, and no product overflows
    let h = [h0 / h0.norm()];
    let Ok(fim) = bound::fisher(cfg, x, &q_v, &h, 1.0) else {
        return false;
    };
    let n = fim.nrows();
    let d: Vec<f64> = (0..n).map(|i| fim[(i, i)]).collect();
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return false;
    }
    let eq = faer::Mat::<f64>::from_fn(n, n, |a, b| fim[(a, b)] / (d[a].sqrt() * d[b].sqrt()));
    match eq.self_adjoint_eigenvalues(Side::Lower) {
        Ok(w) => {
            let (lo, hi) = (w[0], w[n - 1]);
            lo.is_finite() && hi.is_finite() && lo > FIM_RANK_TOL * hi
        }
        Err(_) => false,
    }
}

/// The verdict on one estimate: (converged, reason).
///
/// `fit` is the estimator's own (converged, reason); `noise_var` None skips the detection
/// test, except that an echo the model explains nothing of (e.g. all zeros) is never a target;
/// `threshold` is the GLRT threshold γ of [`detection_threshold`].
#[allow(clippy::too_many_arguments)]
pub fn judge(
    cfg: &FrameConfig,
    x_scaled: &[c64],
    threshold: f64,
    energy: &FitEnergy,
    noise_var: Option<f64>,
    q_v: [f64; 3],
    h0_scaled: c64,
    fit: (bool, &str),
) -> (bool, String) {
    let t = statistic(energy, noise_var.unwrap_or(0.0));
    if energy.scale == 0.0 || energy.energy <= energy.cost {
        return (
            false,
            "no target detected: the echo is zero or the model explains none of it".into(),
        );
    }
    if let Some(var) = noise_var {
        let g = threshold;
        if t.is_nan() || t <= g {
            return (
                false,
                format!(
                    "no target detected: explained energy {t:.3} σ² is below the GLRT threshold \
                     {g:.3} σ² (false-alarm probability {DETECTION_PFA}, σ² = {var:e})"
                ),
            );
        }
    }
    if !dr_identifiable(cfg, x_scaled, q_v, h0_scaled) {
        return (
            false,
            "not identifiable: the Fisher information of the direct reflection is singular at \
             the estimate (PEB = inf; e.g. one transmit and one receive antenna see only the range)"
                .into(),
        );
    }
    (fit.0, fit.1.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_meets_its_union_bound() {
        for (n, d, dof) in [
            (800, 3, 3),
            (400, 3, 3),
            (800, 1, 1),
            (10, 2, 2),
            (80, 3, 30),
        ] {
            let g = detection_threshold(n, d, dof, 1e-3);
            let bound = (d as f64 * (n as f64).ln() + ln_gamma_tail(dof, g)).exp();
            assert!((bound / 1e-3 - 1.0).abs() < 1e-9, "{n} {d}: {g} {bound}");
        }
        // one path on one sample: P(Exp(1) > γ) = 1e-3 exactly at γ = ln 1000
        assert!((detection_threshold(1, 1, 1, 1e-3) - 1000f64.ln()).abs() < 1e-9);
    }

    #[test]
    fn rescaling_is_exact_and_only_outside_the_window() {
        let v = vec![c64::new(3e-5, -1e-6), c64::new(0.0, 2e-5)];
        let (s, f) = rescaled(&v);
        assert!(matches!(s, Cow::Borrowed(_)) && f == 1.0);
        for k in [1e300, 1e-300, 5e-324 / 1e-20] {
            let big: Vec<c64> = v.iter().map(|z| z * k).collect();
            let (s, f) = rescaled(&big);
            let m = s
                .iter()
                .fold(0.0f64, |a, z| a.max(z.re.abs()).max(z.im.abs()));
            assert!((0.5..1.0).contains(&m), "{k}: {m}");
            for (a, b) in s.iter().zip(&big) {
                assert_eq!(a * f, *b, "{k}");
            }
        }
        assert_eq!(rescaled(&[c64::new(0.0, 0.0)]).1, 0.0);
    }

    #[test]
    fn statistic_handles_extreme_scales() {
        let e = FitEnergy {
            energy: 1.0,
            cost: 0.5,
            scale: 1e200,
        };
        assert!((statistic(&e, 1e300) / 5e99 - 1.0).abs() < 1e-9);
        assert_eq!(statistic(&e, 0.0), f64::INFINITY);
        let zero = FitEnergy {
            energy: 0.0,
            cost: 0.0,
            scale: 0.0,
        };
        assert_eq!(statistic(&zero, 1.0), 0.0);
    }
}

//! The tracker's extended Kalman filter on the UE state (x, y, vₓ, v_y) (docs/model.md §10.2).
//!
//! Prediction: nearly constant velocity, white acceleration of density q over the frame
//! interval T_f (the exact discretisation of §10.1). Measurement: Algorithm 1's fix
//! z = (x̂, ŷ, v̂_r), v_r = u·v the radial speed (u the unit vector from the BS to the UE), with
//! the fix's error covariance R (1 + κ) of §10.2. A fix whose normalised innovation squared
//! (NIS) exceeds the χ²₃ gate is tried once more under the maneuver hypothesis (a reflection at
//! the cell boundary, §10.2) and otherwise rejected: the filter coasts and widens P.
//!
//! Fixed-size nalgebra matrices: a 4-state filter is a few hundred flops, so the cost that
//! matters is that of the call, which is why this sits in the core and not in Python.
use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3, Vector4};

/// The process noise of one frame: per axis q [[T³/3, T²/2], [T²/2, T]] (§10.1).
pub fn process_noise(dt: f64, q: f64) -> Matrix4<f64> {
    let mut m = Matrix4::zeros();
    for i in 0..2 {
        m[(i, i)] = q * dt * dt * dt / 3.0;
        m[(i, i + 2)] = q * dt * dt / 2.0;
        m[(i + 2, i)] = q * dt * dt / 2.0;
        m[(i + 2, i + 2)] = q * dt;
    }
    m
}

/// The filter's Gaussian belief about the UE state: the mean x = (x, y, vₓ, v_y) (m, m/s) and
/// its covariance P.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    pub x: Vector4<f64>,
    pub p: Matrix4<f64>,
}

/// x ← F x, P ← F P Fᵀ + Q with F = [[I, T I], [0, I]] (symmetrised).
pub fn predict(b: &Belief, dt: f64, q: f64) -> Belief {
    let mut f = Matrix4::identity();
    f[(0, 2)] = dt;
    f[(1, 3)] = dt;
    let pm = f * b.p * f.transpose() + process_noise(dt, q);
    Belief {
        x: f * b.x,
        p: symmetric(&pm),
    }
}

/// h(x) = (x, y, u·v) and its Jacobian H (3 × 4), seen from the BS at `bs`.
pub fn measurement(x: &Vector4<f64>, bs: [f64; 2]) -> (Vector3<f64>, Matrix3x4<f64>) {
    let (rx, ry) = (x[0] - bs[0], x[1] - bs[1]);
    let d = rx.hypot(ry);
    let (ux, uy) = (rx / d, ry / d);
    let vr = ux * x[2] + uy * x[3];
    #[rustfmt::skip]
    let h = Matrix3x4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0, 1.0, 0.0, 0.0,
        (x[2] - ux * vr) / d, (x[3] - uy * vr) / d, ux, uy,
    );
    (Vector3::new(x[0], x[1], vr), h)
}

/// The largest bias ratio: the second-order bias model holds while σ < ℓ₀; beyond, the bias is
/// taken at the noise level (§10.2).
pub const KAPPA_MAX: f64 = 1.0;

/// κ = min(σ²/ℓ₀², [`KAPPA_MAX`]) with σ² = tr(R_pos)/2, the bias ratio of a fix (§10.2); a
/// non-finite σ² stays non-finite (the update then reports no fix).
pub fn bias_ratio(r: &Matrix3<f64>, bias_length: f64) -> f64 {
    let kappa = 0.5 * (r[(0, 0)] + r[(1, 1)]) / (bias_length * bias_length);
    if kappa.is_finite() {
        kappa.min(KAPPA_MAX)
    } else {
        kappa
    }
}

/// The maneuver envelope of one frame (§10.2): a reflection at the cell boundary flips the
/// velocity component normal to it (a change of up to 2 v_cap) and mirrors the position (a
/// change of up to 2 T v_cap against the constant-velocity prediction); modelled as independent
/// errors of standard deviation v_cap per velocity axis and T v_cap per position axis.
pub fn maneuver_noise(dt: f64, v_cap: f64) -> Matrix4<f64> {
    let (sp, sv) = ((dt * v_cap).powi(2), v_cap * v_cap);
    Matrix4::from_diagonal(&Vector4::new(sp, sp, sv, sv))
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The fix passed the gate and was folded in.
    Updated,
    /// The fix failed the gate under the motion model but passed it under the maneuver
    /// hypothesis, and was folded in with the maneuver-widened prediction.
    Maneuver,
    /// The fix was rejected by the gate; P was widened by the gate inflation.
    Gated,
    /// The innovation covariance was not positive definite or not finite: nothing changed.
    NoFix,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Updated => "updated",
            Outcome::Maneuver => "maneuver",
            Outcome::Gated => "gated",
            Outcome::NoFix => "no-fix",
        }
    }
}

/// The settings of an update.
#[derive(Debug, Clone, Copy)]
pub struct UpdateConfig {
    /// BS position (m).
    pub bs: [f64; 2],
    /// The χ²₃ quantile of the gate.
    pub gate: f64,
    /// Factor on P after a gated fix.
    pub gate_inflation: f64,
    /// ℓ₀ of the bias ratio κ (m).
    pub bias_length: f64,
    /// The maneuver envelope added to P for the second try, or None (no second try).
    pub maneuver: Option<Matrix4<f64>>,
}

/// The result of [`update`].
#[derive(Debug, Clone, Copy)]
pub struct Update {
    /// The belief after the step: the posterior, or the prediction for a gated fix or no fix
    /// (its covariance widened by the gate inflation after a gated fix).
    pub belief: Belief,
    /// The NIS of the hypothesis that was folded in (the maneuver's for [`Outcome::Maneuver`]),
    /// the motion model's for [`Outcome::Gated`], NaN for [`Outcome::NoFix`].
    pub nis: f64,
    /// The bias ratio κ of the fix.
    pub kappa: f64,
    pub outcome: Outcome,
}

struct Innovation {
    nu: Vector3<f64>,
    s_inv: Matrix3<f64>,
    nis: f64,
}

fn innovation(
    p: &Matrix4<f64>,
    h: &Matrix3x4<f64>,
    nu: Vector3<f64>,
    r_eff: &Matrix3<f64>,
) -> Option<Innovation> {
    let s = symmetric3(&(h * p * h.transpose() + r_eff));
    let chol = s.cholesky()?;
    let s_inv = chol.inverse();
    let nis = (nu.transpose() * s_inv * nu)[(0, 0)];
    (nis.is_finite() && s_inv.iter().all(|v| v.is_finite())).then_some(Innovation {
        nu,
        s_inv,
        nis,
    })
}

/// The Joseph-form update x + K ν, (I − K H) P (I − K H)ᵀ + K R Kᵀ with K = P Hᵀ S⁻¹.
fn fold(b: &Belief, h: &Matrix3x4<f64>, r_eff: &Matrix3<f64>, inn: &Innovation) -> Belief {
    let k = b.p * h.transpose() * inn.s_inv;
    let a = Matrix4::identity() - k * h;
    let pn = a * b.p * a.transpose() + k * r_eff * k.transpose();
    Belief {
        x: b.x + k * inn.nu,
        p: symmetric(&pn),
    }
}

/// Fold in a fix z with covariance r, unless the gate rejects it (§10.2).
pub fn update(b: &Belief, z: &Vector3<f64>, r: &Matrix3<f64>, cfg: &UpdateConfig) -> Update {
    let kappa = bias_ratio(r, cfg.bias_length);
    let r_eff = r * (1.0 + kappa); // CRLB noise and the fix's bias (§10.2)
    let (hx, h) = measurement(&b.x, cfg.bs);
    let step = |belief: Belief, nis: f64, outcome: Outcome| Update {
        belief,
        nis,
        kappa,
        outcome,
    };
    if !kappa.is_finite() || !hx.iter().all(|v| v.is_finite()) {
        return step(*b, f64::NAN, Outcome::NoFix);
    }
    let Some(inn) = innovation(&b.p, &h, z - hx, &r_eff) else {
        return step(*b, f64::NAN, Outcome::NoFix);
    };
    if inn.nis <= cfg.gate {
        return step(fold(b, &h, &r_eff, &inn), inn.nis, Outcome::Updated);
    }
    if let Some(qm) = cfg.maneuver {
        let widened = Belief { p: b.p + qm, ..*b };
        if let Some(im) = innovation(&widened.p, &h, z - hx, &r_eff) {
            if im.nis <= cfg.gate {
                return step(fold(&widened, &h, &r_eff, &im), im.nis, Outcome::Maneuver);
            }
        }
    }
    // a rejected fix may be a good one the filter is too sure to accept: widen P so that the
    // next consistent fixes pass the gate (§10.2)
    let coasting = Belief {
        p: b.p * cfg.gate_inflation,
        ..*b
    };
    step(coasting, inn.nis, Outcome::Gated)
}

fn symmetric(m: &Matrix4<f64>) -> Matrix4<f64> {
    (m + m.transpose()) * 0.5
}

fn symmetric3(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(maneuver: Option<Matrix4<f64>>) -> UpdateConfig {
        UpdateConfig {
            bs: [0.0, 0.0],
            gate: 16.26623619623813,
            gate_inflation: 2.0,
            bias_length: 0.5,
            maneuver,
        }
    }

    #[test]
    fn bias_ratio_is_capped_and_keeps_a_non_finite_variance() {
        let r = |v: f64| Matrix3::from_diagonal(&Vector3::new(v, v, 1.0));
        assert_eq!(bias_ratio(&r(0.01), 0.5), 0.01 / 0.25);
        assert_eq!(bias_ratio(&r(4.0), 0.5), KAPPA_MAX);
        assert!(bias_ratio(&r(f64::NAN), 0.5).is_nan());
        assert!(bias_ratio(&r(f64::INFINITY), 0.5).is_infinite());
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let x = Vector4::new(10.0, 20.0, 3.0, -4.0);
        let (_, h) = measurement(&x, [1.0, -2.0]);
        for j in 0..4 {
            let mut e = Vector4::zeros();
            e[j] = 1e-6;
            let num = (measurement(&(x + e), [1.0, -2.0]).0 - measurement(&(x - e), [1.0, -2.0]).0)
                / 2e-6;
            for i in 0..3 {
                assert!((num[i] - h[(i, j)]).abs() < 1e-8, "H[{i},{j}]");
            }
        }
    }

    #[test]
    fn update_equals_the_information_form() {
        // P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹, x⁺ = x + P⁺ Hᵀ R⁻¹ ν for the linearised h, R with (1 + κ)
        let a = Matrix4::new(
            1.0, 0.2, -0.3, 0.1, 0.0, 1.5, 0.4, -0.2, 0.3, 0.0, 2.0, 0.5, -0.1, 0.2, 0.0, 1.2,
        );
        let p = a * a.transpose() + Matrix4::identity();
        let x = Vector4::new(12.0, 25.0, 1.0, 2.0);
        let r = Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.5));
        let (hx, h) = measurement(&x, [0.0, 0.0]);
        let z = hx + Vector3::new(0.05, -0.03, 0.2);
        let u = update(&Belief { x, p }, &z, &r, &cfg(None));
        assert_eq!(u.outcome, Outcome::Updated);
        let re = r * (1.0 + (0.01 + 0.02) / 2.0 / 0.25);
        let info = p.try_inverse().unwrap() + h.transpose() * re.try_inverse().unwrap() * h;
        let pi = info.try_inverse().unwrap();
        let xi = x + pi * h.transpose() * re.try_inverse().unwrap() * (z - hx);
        assert!((u.belief.p - pi).abs().max() < 1e-9 * pi.abs().max());
        assert!((u.belief.x - xi).abs().max() < 1e-9 * xi.abs().max());
    }

    #[test]
    fn an_outlier_is_gated_and_p_widened() {
        let x = Vector4::new(12.0, 25.0, 1.0, 2.0);
        let p = Matrix4::identity() * 0.01;
        let z = Vector3::new(18.0, 25.0, 1.5);
        let u = update(
            &Belief { x, p },
            &z,
            &(Matrix3::identity() * 0.01),
            &cfg(None),
        );
        assert_eq!(u.outcome, Outcome::Gated);
        assert!(u.nis > 1000.0);
        assert_eq!(u.belief, Belief { x, p: p * 2.0 });
    }

    #[test]
    fn a_velocity_flip_passes_as_a_maneuver_but_a_position_jump_does_not() {
        // the UE at 5 m, its radial speed flipped from −4.5 to +4.5 m/s by the d_min reflection
        let x = Vector4::new(0.0, 5.0, 0.0, -4.5);
        let p = Matrix4::from_diagonal(&Vector4::new(1e-6, 1e-6, 0.04, 0.04));
        let r = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 1e-4));
        let b = Belief { x, p };
        let qm = maneuver_noise(0.01, 20.0);
        let flip = Vector3::new(0.0, 5.0, 4.5);
        assert_eq!(update(&b, &flip, &r, &cfg(None)).outcome, Outcome::Gated);
        let u = update(&b, &flip, &r, &cfg(Some(qm)));
        assert_eq!(u.outcome, Outcome::Maneuver);
        assert!((u.belief.x[3] - 4.5).abs() < 0.05, "{}", u.belief.x[3]);
        let jump = Vector3::new(2.0, 5.0, -4.5); // 2 m off: beyond any reflection in 10 ms
        assert_eq!(
            update(&b, &jump, &r, &cfg(Some(qm))).outcome,
            Outcome::Gated
        );
    }

    #[test]
    fn a_singular_innovation_is_no_fix() {
        let x = Vector4::new(12.0, 25.0, 1.0, 2.0);
        let u = update(
            &Belief {
                x,
                p: Matrix4::zeros(),
            },
            &Vector3::new(12.0, 25.0, 1.0),
            &Matrix3::zeros(),
            &cfg(None),
        );
        assert_eq!(u.outcome, Outcome::NoFix);
        let nan = Matrix3::identity() * f64::NAN;
        let u = update(
            &Belief {
                x,
                p: Matrix4::identity(),
            },
            &Vector3::new(12.0, 25.0, 1.0),
            &nan,
            &cfg(None),
        );
        assert_eq!(u.outcome, Outcome::NoFix);
    }

    #[test]
    fn predict_is_f_p_ft_plus_q() {
        let x = Vector4::new(1.0, 2.0, 3.0, 4.0);
        let Belief { x: xn, p: pn } = predict(
            &Belief {
                x,
                p: Matrix4::identity(),
            },
            0.5,
            2.0,
        );
        assert_eq!(xn, Vector4::new(2.5, 4.0, 3.0, 4.0));
        // per axis: [[1 + T², T], [T, 1]] + q [[T³/3, T²/2], [T²/2, T]]
        assert!((pn[(0, 0)] - (1.25 + 2.0 * 0.125 / 3.0)).abs() < 1e-15);
        assert!((pn[(0, 2)] - (0.5 + 0.25)).abs() < 1e-15);
        assert!((pn[(2, 2)] - 2.0).abs() < 1e-15);
    }
}

//! The Cramér–Rao bound of the location problem (docs/model.md §4, "Bound").
//!
//! With all real unknowns η = (p, Re h, Im h) and y = F(p) h + n, n ~ CN(0, σ² I), the Fisher
//! information is FIM = (2/σ²) Re(J_ηᴴ J_η), J_η = [∂(F h)/∂p, F, jF]. The position error bound is
//! PEB = sqrt(tr [FIM⁻¹]_{Q_UE}); the speed bound is sqrt([FIM⁻¹]_{vv}); the AoA bound maps the
//! 2×2 position covariance through ∂θ_0/∂Q_UE.
use crate::c64;
use crate::echo::{self, FrameConfig};
use crate::error::{check_positive, CoreError};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::{Matrix2, Vector2};

/// Lower bounds on the estimation errors (standard deviations).
#[derive(Debug, Clone)]
pub struct Bound {
    /// Position error bound (m).
    pub peb: f64,
    /// Speed bound (m/s).
    pub speed: f64,
    /// AoA θ_0 bound (rad).
    pub aoa: f64,
    /// The full Fisher information over η (row-major, n × n).
    pub fim: Vec<f64>,
    pub n: usize,
}

/// The Fisher information matrix over η = (p, Re h, Im h).
pub fn fisher(
    cfg: &FrameConfig,
    x: &[c64],
    p: &[f64],
    h: &[c64],
    noise_var: f64,
) -> Result<Mat<f64>, CoreError> {
    check_positive("noise_variance", noise_var)?;
    crate::error::check_finite("p", p)?;
    if h.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
        return Err(CoreError::invalid("h", "contains NaN or inf"));
    }
    let (f, jp) = echo::columns_and_jacobian(cfg, x, p, h)?;
    let (np, nh) = (jp.ncols(), f.ncols());
    let n = np + 2 * nh;
    let rows = f.nrows();
    let j = c64::new(0.0, 1.0);
    let col = |c: usize, i: usize| -> c64 {
        if c < np {
            jp[(i, c)]
        } else if c < np + nh {
            f[(i, c - np)]
        } else {
            j * f[(i, c - np - nh)]
        }
    };
    let mut fim = Mat::<f64>::zeros(n, n);
    for a in 0..n {
        for b in a..n {
            let mut s = 0.0;
            for i in 0..rows {
                s += (col(a, i).conj() * col(b, i)).re;
            }
            // a state or gains beyond the range of the model's f64 arithmetic (e.g. a UE at
            // 1e308 m): a named error, not a NaN bound (docs/model.md §4, *Bound*)
            if !s.is_finite() {
                let culprit = if h.iter().any(|v| v.norm_sqr() > f64::MAX.sqrt()) {
                    "h"
                } else {
                    "p"
                };
                return Err(CoreError::invalid(
                    culprit,
                    format!(
                        "the Fisher information is not finite at this state ({s} in entry \
                         ({a}, {b})): the values are beyond the range of f64 arithmetic"
                    ),
                ));
            }
            let v = 2.0 / noise_var * s;
            if !v.is_finite() {
                return Err(CoreError::invalid(
                    "noise_variance",
                    format!("{noise_var:e} is too small: the Fisher information overflows"),
                ));
            }
            fim[(a, b)] = v;
            fim[(b, a)] = v;
        }
    }
    Ok(fim)
}

/// PEB, speed and AoA bounds at the true state; infinite where the FIM is singular.
pub fn crlb(
    cfg: &FrameConfig,
    x: &[c64],
    p: &[f64],
    h: &[c64],
    noise_var: f64,
) -> Result<Bound, CoreError> {
    let fim = fisher(cfg, x, p, h, noise_var)?;
    let n = fim.nrows();
    let flat: Vec<f64> = (0..n * n).map(|i| fim[(i / n, i % n)]).collect();
    // equilibrate before the Cholesky: the parameters have very different scales
    let scale: Vec<f64> = (0..n)
        .map(|i| fim[(i, i)].max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let scaled = Mat::<f64>::from_fn(n, n, |a, b| fim[(a, b)] / (scale[a] * scale[b]));
    let Ok(llt) = scaled.llt(Side::Lower) else {
        return Ok(Bound {
            peb: f64::INFINITY,
            speed: f64::INFINITY,
            aoa: f64::INFINITY,
            fim: flat,
            n,
        });
    };
    let mut e = Mat::<f64>::zeros(n, 3);
    for c in 0..3 {
        e[(c, c)] = 1.0;
    }
    let sol = llt.solve(&e);
    let inv = |a: usize, b: usize| sol[(a, b)] / (scale[a] * scale[b]);
    let cov_q = Matrix2::new(inv(0, 0), inv(0, 1), inv(1, 0), inv(1, 1));
    let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
    let sin = (1.0 - los.cos * los.cos).max(f64::MIN_POSITIVE).sqrt();
    let g: Vector2<f64> = -los.d_cos / sin; // ∂θ_0/∂Q = −(1/sin θ) ∂cos θ/∂Q
    Ok(Bound {
        peb: cov_q.trace().max(0.0).sqrt(),
        speed: inv(2, 2).max(0.0).sqrt(),
        aoa: (g.transpose() * cov_q * g)[(0, 0)].max(0.0).sqrt(),
        fim: flat,
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{paper_cfg, test_state, test_x};

    #[test]
    fn bound_scales_with_noise_and_antennas() {
        let (p, h) = test_state();
        let cfg8 = paper_cfg(8, 8);
        let x8 = test_x(&cfg8, 1);
        let b1 = crlb(&cfg8, &x8, &p, &h, 1e-9).unwrap();
        let b4 = crlb(&cfg8, &x8, &p, &h, 4e-9).unwrap();
        assert!(b1.peb.is_finite() && b1.peb > 0.0);
        // the bound is a standard deviation: ×4 noise power → ×2 bound
        assert!((b4.peb / b1.peb - 2.0).abs() < 1e-9);
        assert!((b4.speed / b1.speed - 2.0).abs() < 1e-9);
        assert!((b4.aoa / b1.aoa - 2.0).abs() < 1e-9);
        assert!(crlb(&cfg8, &x8, &p, &h, 0.0).is_err());
    }

    #[test]
    fn a_state_beyond_f64_is_a_named_error_not_nan() {
        let (p, h) = test_state();
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 1);
        let huge = vec![1e308; p.len()];
        assert_eq!(
            crlb(&cfg, &x, &huge, &h, 1e-14).unwrap_err().argument(),
            "p"
        );
        let big_h: Vec<c64> = h.iter().map(|_| c64::new(1e300, 0.0)).collect();
        assert_eq!(
            crlb(&cfg, &x, &p, &big_h, 1e-14).unwrap_err().argument(),
            "h"
        );
        assert_eq!(
            crlb(&cfg, &x, &p, &h, 1e-320).unwrap_err().argument(),
            "noise_variance"
        );
    }
}

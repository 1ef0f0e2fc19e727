//! Location estimators (docs/model.md §4): Algorithm 1 ([`als_gn`], with its initialiser [`init`]) and
//! the subspace baselines of the paper's Fig. 3:
//! 2-D MUSIC ([`MUSIC`]) and 2-D TLS-ESPRIT ([`ESPRIT`]) over (delay, angle), both on the same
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

use crate::error::CoreError;

/// Algorithm 1 ([`init::locate_proposed`]) on frame `i` of `frames` (its prior, if any, as a
/// first start) with the honest output of [`verdict`] (docs/model.md §4, *Honest output*): the
/// echo and the transmit block are rescaled by powers of two when far from unit magnitude (ĥ
/// and the cost are returned in the caller's units; a cost beyond f64 is inf and the fit is
/// then not `converged`), and the fit is `converged` only if it converged, the target is
/// detected (`noise_variance` None: only a zero echo fails) and its position is identifiable.
/// Returns (fit, converged, reason).
pub fn locate_proposed(
    frames: &Frames<'_>,
    i: usize,
    k: usize,
    ip: &init::InitParams,
    gn: &als_gn::GnParams,
    noise_variance: Option<f64>,
) -> Result<(als_gn::Fit, bool, String), CoreError> {
    let (cfg, (y, x)) = (frames.cfg, frames.frame(i));
    let prior = frames
        .priors
        .map(|p| [p[3 * i], p[3 * i + 1], p[3 * i + 2]]);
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
pub use esprit::ESPRIT;
pub use music::MUSIC;
pub use subspace::{Baseline, SubspaceEstimate, SubspaceParams};

#[cfg(test)]
mod tests;

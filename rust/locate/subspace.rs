//! Shared pre-processing and post-processing of the MUSIC and TLS-ESPRIT baselines (docs/model.md §4,
//! "Baselines").
//!
//! # The model the subspace methods see
//! Removing the common transmit factor `u[n,m](φ) = a_n^H(φ) x_{n,m}` from the echo leaves, per
//! path `k`, the response `h_k D[m] z_k(n, r)` with `D[m] = e^{j2π f_d m T_sym}` and
//!
//! `z_k(n, r) = exp(−j[2π f_n τ_k + κ_n r cos θ_k])`,  `f_n = (n+1) Δf`,  `κ_n = 2π (f_c + f_n) d_A / c`.
//!
//! Because `κ_n` grows with `n` the phase is bilinear, not a pure 2-D harmonic:
//! `Φ = const + α n' + β r' + γ n' r'` in coordinates centred on the array (`n' = n − n̄`,
//! `r' = r − r̄`), with
//!
//! - `α = 2π Δf (τ + r̄ d_A cos θ / c)` — the delay referred to the array centre,
//! - `β = κ_{n̄} cos θ` — the spatial frequency at the centre subcarrier,
//! - `γ = 2π Δf d_A cos θ / c` — a cross term of at most ~4e-5 rad.
//!
//! The estimators fit pure 2-D harmonics `s(α, β)[i, l] = e^{−j(α i' + β l')}` on centred sub-arrays
//! and map `(α, β)` back to `(c τ, θ)` exactly through the two relations above. With symmetric
//! sub-array offsets and forward–backward averaging the cross term only multiplies the smoothed
//! covariance of one path by a *real* matrix, which leaves the phase of its principal eigenvector
//! — and so the MUSIC maximum and the TLS-ESPRIT rotation phases — exactly at `(α, β)`: a single
//! noise-free path is recovered exactly.
//!
//! # Removing the transmit modulation
//! The beam is not assumed: `y[n,m,:]` is divided by `û[n,m] = a_n^H(φ̂) x_{n,m}` (a regularised
//! division, `y û^* / (|û|² + λ)` with `λ = guard · mean |û|²`, so nulls of the beam do not blow up
//! the noise). The first `φ̂` is the best direction of a single-path matched scan over `cos φ`
//! (per subcarrier, the symbols summed coherently, Doppler ignored); the estimate of `θ̂_0` then
//! replaces `φ̂` and the estimate is repeated (at most `passes` in all, until `cos θ̂_0` settles). With `φ̂ ≠ φ` the ratio
//! `u / û` is a per-subcarrier factor common to all paths: its phase is linear in `κ_n`, which
//! shifts all delays by `(N_T − 1) d_A (cos φ − cos φ̂) / 2`, and its magnitude is nearly flat, so the
//! angle is right to second order after the first pass and the delay after the second.
//!
//! # Decorrelation
//! The K + 1 paths are coherent, so the covariance is smoothed over all `P_n × P_r` sub-arrays of
//! `L_n` subcarriers × `L_r` antennas (every OFDM symbol a further snapshot), then
//! forward–backward averaged: rank up to `min(L_n L_r, 2 P_n P_r)`. A single path has nothing
//! to decorrelate: by default (`SubspaceParams::smoothing = None`) MUSIC gives it one
//! sub-array, the whole N_c × N_R aperture (smoothing to `N_R/2 + 1` antennas would widen its
//! beam by ~1.6× at N_R = 8); TLS-ESPRIT keeps the smoothing by default (measured better). The single noise-free path stays exact: with one centred sub-array the cross
//! term still multiplies the forward–backward covariance by a real matrix.
//!
//! # From paths to the result
//! - Per-symbol least-squares gains of the K + 1 fitted responses (exact wideband model) on the
//!   de-modulated data give each path's power; the DR is the path with the **smallest path length**
//!   among those whose power is at least `dr_power_ratio` × the strongest (the DR is the first and
//!   the strongest path, docs/model.md §2; the ratio only keeps weak spurious components from
//!   claiming it).
//! - Speed: the DR's per-symbol gain progresses as `e^{j2π f_d m T_sym}`; `f_d` is the phase of the
//!   lag-one correlation `Σ_m g_{m+1} g_m^*` divided by `2π T_sym` (exact for one noise-free path,
//!   unambiguous for `|f_d| < 1/(2 T_sym)`), `v = f_d c / (2 f_c)`; `v = 0` when `M = 1`.
//! - Position `Q̂ = Q_BS + (c τ̂_0 / 2)(cos θ̂_0 e_x + sin θ̂_0 e_y)` (eq. 37).
//! - Gains: the least-squares `ĥ` of the full model `F(p̂)` (`echo::columns`) on `y`, DR first.
use crate::c64;
use crate::echo::FrameConfig;
use crate::error::{check_finite, CoreError};
use crate::steering::{conj_steering_into, wavenumber};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use std::f64::consts::PI;

/// Tuning of the subspace baselines; `Default` gives the values documented on each field.
#[derive(Debug, Clone, PartialEq)]
pub struct SubspaceParams {
    /// 2-D spatial smoothing: `None` (default) smooths when it is needed — MUSIC for more than
    /// one path (`n_paths_total ≥ 2`) or when a sub-array size is given, TLS-ESPRIT always;
    /// `Some(true)` always; `Some(false)` never (one sub-array, the whole N_c × N_R aperture).
    /// A single path has nothing to decorrelate, and smoothing costs MUSIC most of the aperture.
    pub smoothing: Option<bool>,
    /// `L_n`, subcarriers per smoothing sub-array; `None` = `N_c / 2 + 1`.
    pub subarray_sub: Option<usize>,
    /// `L_r`, antennas per smoothing sub-array; `None` = `N_R / 2 + 1`.
    pub subarray_rx: Option<usize>,
    /// MUSIC grid points along the path length (over `path_range_m`). Default 128.
    pub grid_path: usize,
    /// MUSIC grid points along `cos θ ∈ [−1, 1]`, also the coarse transmit-direction scan. Default 128.
    pub grid_angle: usize,
    /// Path-length search range `[min, max)` in m; `None` = `[0, c / Δf)`, the unambiguous range.
    /// MUSIC searches only inside it; ESPRIT reports path lengths modulo `c / Δf` from `min`.
    pub path_range_m: Option<(f64, f64)>,
    /// Maximum estimation passes, each removing the transmit modulation with the previous `θ̂_0`;
    /// stops early once `cos θ̂_0` changes by less than 1e-10. Default 4 (2 usually suffice).
    pub passes: usize,
    /// Relative regularisation `λ / mean |û|²` of the transmit-modulation division. Default 1e-3.
    pub guard: f64,
    /// Forward–backward averaging of the smoothed covariance. Default true.
    pub forward_backward: bool,
    /// The DR is the shortest path among those with power ≥ this ratio × the strongest. Default 0.1.
    pub dr_power_ratio: f64,
    /// Per-sample noise variance σ² of the echo for the detection test
    /// ([`verdict`](super::verdict), docs/model.md §4 *Honest output*); `None` (default) skips
    /// the test (a zero echo is still never a target).
    pub noise_variance: Option<f64>,
}

impl Default for SubspaceParams {
    fn default() -> Self {
        SubspaceParams {
            smoothing: None,
            subarray_sub: None,
            subarray_rx: None,
            grid_path: 128,
            grid_angle: 128,
            path_range_m: None,
            passes: 4,
            guard: 1e-3,
            forward_backward: true,
            dr_power_ratio: 0.1,
            noise_variance: None,
        }
    }
}

/// The result of a subspace baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct SubspaceEstimate {
    /// Q̂_UE in the plane (m).
    pub position: [f64; 2],
    /// Radial speed v̂ (m/s) from the DR's Doppler progression across the symbols.
    pub speed: f64,
    /// θ̂_0 (rad, from the array axis), eq. (37).
    pub aoa: f64,
    /// τ̂_0 = 2 d̂ / c (s), the DR round-trip delay.
    pub tau0: f64,
    /// The estimated paths `(c τ (m), θ (rad))`, the DR first, then by increasing path length.
    /// Fewer than `n_paths_total` when MUSIC finds fewer distinct peaks.
    pub paths: Vec<(f64, f64)>,
    /// Least-squares gains ĥ of the full model F(p̂) on y, in the order of `paths`.
    pub gains: Vec<c64>,
    /// Whether the estimate is a detected, identifiable target (docs/model.md §4, *Honest
    /// output*); the closed-form methods have no convergence test of their own.
    pub converged: bool,
    /// Why not, or "closed form (no iteration)".
    pub reason: String,
}

/// One fitted 2-D harmonic: centred-sub-array phase slopes `(α, β)` (rad per subcarrier, per
/// antenna).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Harmonic {
    pub alpha: f64,
    pub beta: f64,
}

/// Everything the per-method core needs.
pub(crate) struct Prepared {
    /// L_n, L_r.
    pub ln: usize,
    pub lr: usize,
    /// Signal subspace, L × d (L = L_n L_r, index `i·L_r + l`), the d dominant eigenvectors.
    pub es: Mat<c64>,
    /// Number of paths d = K + 1.
    pub d: usize,
    pub map: Mapping,
    /// MUSIC grid sizes (path length, cos θ).
    pub grid: (usize, usize),
}

/// The affine map between `(α, β)` and `(path length, cos θ)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Mapping {
    /// 2π Δf / c (rad per subcarrier per metre of path).
    pub alpha_per_m: f64,
    /// κ at the centre subcarrier.
    pub kappa_mid: f64,
    /// r̄ d_A (m): centre of the receive array.
    pub rbar_d: f64,
    /// Path-length search range [min, max) and the unambiguous period c / Δf.
    pub range: (f64, f64),
    pub period: f64,
}

impl Mapping {
    fn new(cfg: &FrameConfig, range: (f64, f64)) -> Self {
        let nbar = (cfg.n_sub as f64 - 1.0) / 2.0;
        let f_mid = cfg.carrier_hz + (nbar + 1.0) * cfg.subcarrier_spacing_hz;
        Mapping {
            alpha_per_m: 2.0 * PI * cfg.subcarrier_spacing_hz / cfg.c,
            kappa_mid: wavenumber(f_mid, cfg.spacing_m, cfg.c),
            rbar_d: (cfg.n_rx as f64 - 1.0) / 2.0 * cfg.spacing_m,
            range,
            period: cfg.c / cfg.subcarrier_spacing_hz,
        }
    }

    /// α of a path length at cos θ.
    pub fn alpha(&self, length: f64, cos: f64) -> f64 {
        self.alpha_per_m * (length + self.rbar_d * cos)
    }

    /// β of cos θ.
    pub fn beta(&self, cos: f64) -> f64 {
        self.kappa_mid * cos
    }

    /// `(path length in [min, min + period), θ)` of a harmonic.
    pub fn path(&self, h: Harmonic) -> (f64, f64) {
        let cos = (h.beta / self.kappa_mid).clamp(-1.0, 1.0);
        let raw = h.alpha / self.alpha_per_m - self.rbar_d * cos;
        let length = self.range.0 + (raw - self.range.0).rem_euclid(self.period);
        (length, cos.acos())
    }

    /// Whether the search range covers a whole period (MUSIC then wraps in α).
    pub fn full_period(&self) -> bool {
        self.range.1 - self.range.0 >= self.period * (1.0 - 1e-12)
    }
}

/// Checked sizes and ranges of one call.
#[derive(Debug)]
struct Checked {
    ln: usize,
    lr: usize,
    range: (f64, f64),
}

fn check(
    cfg: &FrameConfig,
    y: &[c64],
    x: &[c64],
    d: usize,
    params: &SubspaceParams,
    baseline: &Baseline,
) -> Result<Checked, CoreError> {
    cfg.validate()?;
    if cfg.n_sub < 2 {
        return Err(CoreError::invalid(
            "n_sub",
            "the subspace baselines need at least 2 subcarriers",
        ));
    }
    if cfg.n_rx < 2 {
        return Err(CoreError::invalid(
            "n_rx",
            "the subspace baselines need at least 2 receive antennas",
        ));
    }
    let finite = |name, v: &[c64]| {
        if v.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
            Ok(())
        } else {
            Err(CoreError::invalid(name, "contains NaN or inf"))
        }
    };
    cfg.check_y_shape(y)?;
    finite("y", y)?;
    cfg.check_x_shape(x)?;
    finite("x", x)?;
    if x.iter().all(|z| z.norm_sqr() == 0.0) {
        return Err(CoreError::invalid(
            "x",
            "is all zeros: no transmit signal to remove",
        ));
    }
    let sized = params.subarray_sub.is_some() || params.subarray_rx.is_some();
    if params.smoothing == Some(false) && sized {
        return Err(CoreError::invalid(
            "smoothing",
            "false (the whole array) contradicts a given sub-array size",
        ));
    }
    // automatic: smoothing for more than one path, and for one path when the method asks for it
    // (`Baseline::smooth_one_path`)
    let (ln, lr) = if params
        .smoothing
        .unwrap_or(d > 1 || sized || baseline.smooth_one_path)
    {
        (
            params
                .subarray_sub
                .unwrap_or(cfg.n_sub / 2 + 1)
                .min(cfg.n_sub),
            params.subarray_rx.unwrap_or(cfg.n_rx / 2 + 1).min(cfg.n_rx),
        )
    } else {
        (cfg.n_sub, cfg.n_rx)
    };
    if let Some(v) = params.subarray_sub {
        if v < 2 || v > cfg.n_sub {
            return Err(CoreError::invalid(
                "subarray_sub",
                format!("must be in [2, n_sub = {}], got {v}", cfg.n_sub),
            ));
        }
    }
    if let Some(v) = params.subarray_rx {
        if v < 2 || v > cfg.n_rx {
            return Err(CoreError::invalid(
                "subarray_rx",
                format!("must be in [2, n_rx = {}], got {v}", cfg.n_rx),
            ));
        }
    }
    if params.grid_path < 4 || params.grid_path > 1 << 16 {
        return Err(CoreError::invalid(
            "grid_path",
            format!("must be in [4, 65536], got {}", params.grid_path),
        ));
    }
    if params.grid_angle < 4 || params.grid_angle > 1 << 16 {
        return Err(CoreError::invalid(
            "grid_angle",
            format!("must be in [4, 65536], got {}", params.grid_angle),
        ));
    }
    if params.passes == 0 || params.passes > 100 {
        return Err(CoreError::invalid(
            "passes",
            format!("must be in [1, 100], got {}", params.passes),
        ));
    }
    if !(params.guard.is_finite() && params.guard >= 0.0) {
        return Err(CoreError::invalid(
            "guard",
            format!("must be finite and >= 0, got {}", params.guard),
        ));
    }
    if let Some(v) = params.noise_variance {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CoreError::invalid(
                "noise_variance",
                format!("must be finite and >= 0, got {v}"),
            ));
        }
    }
    if !(params.dr_power_ratio.is_finite() && (0.0..=1.0).contains(&params.dr_power_ratio)) {
        return Err(CoreError::invalid(
            "dr_power_ratio",
            format!("must be in [0, 1], got {}", params.dr_power_ratio),
        ));
    }
    let period = cfg.c / cfg.subcarrier_spacing_hz;
    let range = params.path_range_m.unwrap_or((0.0, period));
    check_finite("path_range_m", &[range.0, range.1])?;
    if range.0 < 0.0 || range.1 <= range.0 {
        return Err(CoreError::invalid(
            "path_range_m",
            format!(
                "must satisfy 0 <= min < max, got ({}, {})",
                range.0, range.1
            ),
        ));
    }
    let range = (range.0, range.1.min(range.0 + period));
    let l = ln * lr;
    let ranks = 2 * (cfg.n_sub - ln + 1) * (cfg.n_rx - lr + 1);
    let limit = (l - 1).min(ranks).min((baseline.max_paths)(ln, lr));
    if d == 0 || d > limit {
        return Err(CoreError::invalid(
            "n_paths_total",
            format!("must be in [1, {limit}] for sub-arrays of {ln} subcarriers x {lr} antennas, got {d}"),
        ));
    }
    Ok(Checked { ln, lr, range })
}

/// `û[n,m] = a_n^H(φ) x_{n,m}` for direction cosine `cos`, row-major (N_c, M).
fn transmit_factor(cfg: &FrameConfig, x: &[c64], cos: f64) -> Vec<c64> {
    let (nsym, nt) = (cfg.n_sym, cfg.n_tx);
    let mut u = vec![c64::new(0.0, 0.0); cfg.n_sub * nsym];
    let mut a = vec![c64::new(0.0, 0.0); nt];
    for n in 0..cfg.n_sub {
        conj_steering_into(cfg.kappa(n), cos, &mut a);
        for m in 0..nsym {
            let xs = &x[(n * nsym + m) * nt..(n * nsym + m + 1) * nt];
            u[n * nsym + m] = xs.iter().zip(&a).map(|(xv, av)| xv * av).sum();
        }
    }
    u
}

/// Single-path matched scan for the transmit direction: Σ_n |Σ_m û^* b_n^H y|² / (Σ_m |û|² + λ).
fn scan_score(cfg: &FrameConfig, y: &[c64], x: &[c64], cos: f64, guard: f64) -> f64 {
    let u = transmit_factor(cfg, x, cos);
    let (nsym, nr) = (cfg.n_sym, cfg.n_rx);
    let mean = u.iter().map(|v| v.norm_sqr()).sum::<f64>() / u.len() as f64;
    let lam = guard * mean + f64::MIN_POSITIVE;
    let mut b = vec![c64::new(0.0, 0.0); nr];
    let mut total = 0.0;
    for n in 0..cfg.n_sub {
        conj_steering_into(cfg.kappa(n), cos, &mut b);
        let mut num = c64::new(0.0, 0.0);
        let mut den = 0.0;
        for m in 0..nsym {
            let row = (n * nsym + m) * nr;
            let by: c64 = y[row..row + nr]
                .iter()
                .zip(&b)
                .map(|(yv, bv)| yv * bv)
                .sum();
            let um = u[n * nsym + m];
            num += um.conj() * by;
            den += um.norm_sqr();
        }
        total += num.norm_sqr() / (den + lam * nsym as f64);
    }
    total
}

/// Coarse transmit direction cosine: grid over cos ∈ [−1, 1], then golden-section refinement.
fn coarse_cos(cfg: &FrameConfig, y: &[c64], x: &[c64], params: &SubspaceParams) -> f64 {
    let g = params.grid_angle;
    let step = 2.0 / (g - 1) as f64;
    let mut best = (f64::NEG_INFINITY, 0.0);
    for i in 0..g {
        let c = -1.0 + i as f64 * step;
        let s = scan_score(cfg, y, x, c, params.guard);
        if s > best.0 {
            best = (s, c);
        }
    }
    let (mut lo, mut hi) = ((best.1 - step).max(-1.0), (best.1 + step).min(1.0));
    let gr = (5f64.sqrt() - 1.0) / 2.0;
    let mut c1 = hi - gr * (hi - lo);
    let mut c2 = lo + gr * (hi - lo);
    let mut f1 = scan_score(cfg, y, x, c1, params.guard);
    let mut f2 = scan_score(cfg, y, x, c2, params.guard);
    for _ in 0..40 {
        if f1 >= f2 {
            hi = c2;
            c2 = c1;
            f2 = f1;
            c1 = hi - gr * (hi - lo);
            f1 = scan_score(cfg, y, x, c1, params.guard);
        } else {
            lo = c1;
            c1 = c2;
            f1 = f2;
            c2 = lo + gr * (hi - lo);
            f2 = scan_score(cfg, y, x, c2, params.guard);
        }
    }
    let c = 0.5 * (lo + hi);
    if scan_score(cfg, y, x, c, params.guard) >= best.0 {
        c
    } else {
        best.1
    }
}

/// De-modulated data z[n,m,r] = y û^* / (|û|² + λ), same layout as y.
fn demodulate(cfg: &FrameConfig, y: &[c64], x: &[c64], cos: f64, guard: f64) -> Vec<c64> {
    let u = transmit_factor(cfg, x, cos);
    let mean = u.iter().map(|v| v.norm_sqr()).sum::<f64>() / u.len() as f64;
    let lam = guard * mean + f64::MIN_POSITIVE;
    let nr = cfg.n_rx;
    let mut z = vec![c64::new(0.0, 0.0); y.len()];
    for (nm, uv) in u.iter().enumerate() {
        let w = uv.conj() / (uv.norm_sqr() + lam);
        for r in 0..nr {
            z[nm * nr + r] = y[nm * nr + r] * w;
        }
    }
    z
}

/// The 2-D spatially/frequency smoothed (and forward–backward averaged) covariance, L × L.
fn smoothed_covariance(cfg: &FrameConfig, z: &[c64], ln: usize, lr: usize, fb: bool) -> Mat<c64> {
    let (nsym, nr) = (cfg.n_sym, cfg.n_rx);
    let (pn, pr) = (cfg.n_sub - ln + 1, cfg.n_rx - lr + 1);
    let l = ln * lr;
    let snaps = nsym * pn * pr;
    let data = Mat::<c64>::from_fn(l, snaps, |p, s| {
        let (i, li) = (p / lr, p % lr);
        let m = s % nsym;
        let n0 = (s / nsym) % pn;
        let r0 = s / (nsym * pn);
        z[((n0 + i) * nsym + m) * nr + r0 + li]
    });
    let scale = 1.0 / snaps as f64;
    let r = &data * data.adjoint();
    let r = Mat::from_fn(l, l, |p, q| r[(p, q)] * scale);
    if !fb {
        return r;
    }
    Mat::from_fn(l, l, |p, q| {
        (r[(p, q)] + r[(l - 1 - p, l - 1 - q)].conj()) * 0.5
    })
}

/// The exact wideband response of each path over (n, r), rows `n·N_R + r`.
fn responses(cfg: &FrameConfig, paths: &[(f64, f64)]) -> Mat<c64> {
    let nr = cfg.n_rx;
    Mat::from_fn(cfg.n_sub * nr, paths.len(), |row, k| {
        let (n, r) = (row / nr, row % nr);
        let (length, theta) = paths[k];
        c64::cis(-(2.0 * PI * cfg.freq(n) * length / cfg.c + cfg.kappa(n) * r as f64 * theta.cos()))
    })
}

/// Ridge-regularised least squares (A^H A + λ I)^{-1} A^H B with λ = 1e-12 · tr(A^H A) / cols:
/// always finite, equal to the LS solution to ~1e-12 when A is well conditioned.
pub(crate) fn ridge_lstsq(a: MatRef<'_, c64>, b: MatRef<'_, c64>) -> Mat<c64> {
    let k = a.ncols();
    let mut g = a.adjoint() * a;
    let tr: f64 = (0..k).map(|i| g[(i, i)].re).sum();
    let lam = 1e-12 * tr / k.max(1) as f64 + f64::MIN_POSITIVE;
    for i in 0..k {
        g[(i, i)] += c64::new(lam, 0.0);
    }
    let rhs = a.adjoint() * b;
    match g.llt(Side::Lower) {
        Ok(llt) => {
            let s = llt.solve(&rhs);
            if s.col_iter()
                .all(|c| c.iter().all(|v| v.re.is_finite() && v.im.is_finite()))
            {
                s
            } else {
                Mat::zeros(k, b.ncols())
            }
        }
        Err(_) => Mat::zeros(k, b.ncols()),
    }
}

/// The per-method step: harmonics `(α, β)` from the prepared signal subspace (at most `d`).
pub(crate) type Core = fn(&Prepared) -> Vec<Harmonic>;

/// What each subspace method supplies to the shared driver [`estimate`].
pub struct Baseline {
    /// The harmonics from the signal subspace.
    pub(crate) core: Core,
    /// Smooth a single path by default (`SubspaceParams::smoothing = None`).
    pub(crate) smooth_one_path: bool,
    /// The most paths sub-arrays of `L_n` subcarriers × `L_r` antennas resolve, beyond the
    /// covariance's rank.
    pub(crate) max_paths: fn(usize, usize) -> usize,
}

impl Baseline {
    /// The location estimate of one frame: `y` is the echo (N_c, M, N_R), `x` the transmit
    /// block (N_c, M, N_T), both flattened row-major; `n_paths_total = K + 1`.
    pub fn estimate(
        &self,
        cfg: &FrameConfig,
        y: &[c64],
        x: &[c64],
        n_paths_total: usize,
        params: &SubspaceParams,
    ) -> Result<SubspaceEstimate, CoreError> {
        estimate(cfg, y, x, n_paths_total, params, self)
    }
}

/// One pass: demodulate with `cos_tx`, smooth, decompose, run the core, sort the paths.
struct PassResult {
    paths: Vec<(f64, f64)>,
    dr: usize,
    speed: f64,
}

/// The fixed inputs of one call.
struct Call<'a> {
    cfg: &'a FrameConfig,
    y: &'a [c64],
    x: &'a [c64],
    d: usize,
    chk: Checked,
    params: &'a SubspaceParams,
    core: Core,
}

fn one_pass(call: &Call<'_>, cos_tx: f64) -> Result<PassResult, CoreError> {
    let Call {
        cfg,
        y,
        x,
        d,
        ref chk,
        params,
        core,
    } = *call;
    let z = demodulate(cfg, y, x, cos_tx, params.guard);
    let r = smoothed_covariance(cfg, &z, chk.ln, chk.lr, params.forward_backward);
    let evd = r.self_adjoint_eigen(Side::Lower).map_err(|_| {
        CoreError::invalid("y", "eigen-decomposition of the smoothed covariance failed")
    })?;
    let u = evd.U();
    let l = u.nrows();
    let es = Mat::from_fn(l, d, |p, k| u[(p, l - 1 - k)]);
    let prep = Prepared {
        ln: chk.ln,
        lr: chk.lr,
        es,
        d,
        map: Mapping::new(cfg, chk.range),
        grid: (params.grid_path, params.grid_angle),
    };
    let mut harmonics: Vec<Harmonic> = core(&prep)
        .into_iter()
        .filter(|h| h.alpha.is_finite() && h.beta.is_finite())
        .collect();
    if harmonics.is_empty() {
        // A degenerate subspace (e.g. pure zeros): fall back to the transmit direction at the
        // start of the range so the result stays finite.
        harmonics.push(Harmonic {
            alpha: prep.map.alpha(chk.range.0, cos_tx),
            beta: prep.map.beta(cos_tx),
        });
    }
    let mut paths: Vec<(f64, f64)> = harmonics.iter().map(|h| prep.map.path(*h)).collect();
    paths.sort_by(|a, b| a.0.total_cmp(&b.0));

    // Per-symbol LS gains of the fitted responses: path powers, then the DR's Doppler.
    let a = responses(cfg, &paths);
    let (nsym, nr) = (cfg.n_sym, cfg.n_rx);
    let zm = Mat::<c64>::from_fn(cfg.n_sub * nr, nsym, |row, m| {
        z[((row / nr) * nsym + m) * nr + row % nr]
    });
    let g = ridge_lstsq(a.as_ref(), zm.as_ref());
    let power: Vec<f64> = (0..paths.len())
        .map(|k| (0..nsym).map(|m| g[(k, m)].norm_sqr()).sum())
        .collect();
    let pmax = power.iter().cloned().fold(0.0, f64::max);
    let dr = (0..paths.len())
        .find(|&k| power[k] >= params.dr_power_ratio * pmax)
        .unwrap_or(0);
    let mut lag = c64::new(0.0, 0.0);
    for m in 0..nsym.saturating_sub(1) {
        lag += g[(dr, m + 1)] * g[(dr, m)].conj();
    }
    let fd = if nsym > 1 {
        lag.arg() / (2.0 * PI * cfg.symbol_time_s)
    } else {
        0.0
    };
    let speed = fd * cfg.c / (2.0 * cfg.carrier_hz);
    Ok(PassResult { paths, dr, speed })
}

/// The energies of the baselines' own fitted model (for the detection test, docs/model.md §4,
/// *Honest output*): per symbol m, y[·, m, ·] on the K + 1 fitted responses times the transmit
/// factor a_n^H(φ̂) x_{n,m} at the DR angle, with free gains per symbol and path (the model the
/// methods estimate the speed from; a wrong speed does not spoil it).
fn per_symbol_fit(
    cfg: &FrameConfig,
    y: &[c64],
    x: &[c64],
    paths: &[(f64, f64)],
    cos_dr: f64,
    scale: f64,
) -> super::verdict::FitEnergy {
    let a = responses(cfg, paths);
    let u = transmit_factor(cfg, x, cos_dr);
    let (nsym, nr) = (cfg.n_sym, cfg.n_rx);
    let rows = cfg.n_sub * nr;
    let (mut energy, mut cost) = (0.0, 0.0);
    for m in 0..nsym {
        let am = Mat::<c64>::from_fn(rows, paths.len(), |row, k| {
            a[(row, k)] * u[(row / nr) * nsym + m]
        });
        let ym = Mat::<c64>::from_fn(rows, 1, |row, _| y[((row / nr) * nsym + m) * nr + row % nr]);
        let g = ridge_lstsq(am.as_ref(), ym.as_ref());
        let r = &ym - &am * &g;
        energy += ym.col(0).iter().map(|v| v.norm_sqr()).sum::<f64>();
        cost += r.col(0).iter().map(|v| v.norm_sqr()).sum::<f64>();
    }
    super::verdict::FitEnergy {
        energy,
        cost,
        scale,
    }
}

/// The shared driver of both baselines.
pub(crate) fn estimate(
    cfg: &FrameConfig,
    y: &[c64],
    x: &[c64],
    n_paths_total: usize,
    params: &SubspaceParams,
    baseline: &Baseline,
) -> Result<SubspaceEstimate, CoreError> {
    let chk = check(cfg, y, x, n_paths_total, params, baseline)?;
    // far from unit magnitude the covariances and the gains overflow or underflow: work on
    // copies scaled by powers of two (exact; ordinary data are not touched)
    let (y_s, sy) = super::verdict::rescaled(y);
    let (x_s, sx) = super::verdict::rescaled(x);
    let (y, x) = (&*y_s, &*x_s);
    let call = Call {
        cfg,
        y,
        x,
        d: n_paths_total,
        chk,
        params,
        core: baseline.core,
    };
    let mut cos_tx = coarse_cos(cfg, y, x, params);
    let mut res = one_pass(&call, cos_tx)?;
    for _ in 1..params.passes {
        let next = res.paths[res.dr].1.cos();
        // A change of δ in cos φ̂ moves the delays by ~(N_T − 1) d_A δ / 2: 1e-10 is ~1e-12 m.
        if (next - cos_tx).abs() < 1e-10 {
            break;
        }
        cos_tx = next;
        res = one_pass(&call, cos_tx)?;
    }
    let (l0, th0) = res.paths[res.dr];
    let q = cfg.frame.point(l0 / 2.0, th0);
    let mut paths = vec![(l0, th0)];
    paths.extend(
        res.paths
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != res.dr)
            .map(|(_, p)| *p),
    );

    // Gains of the full model at the estimated state p = (Q, v, θ_1.., L_1..).
    let mut p = vec![q.x, q.y, res.speed];
    p.extend(paths[1..].iter().map(|pk| pk.1));
    p.extend(paths[1..].iter().map(|pk| pk.0));
    let gains: Vec<c64> = match crate::echo::columns(cfg, x, &p) {
        Ok(f) => {
            let yv = MatRef::from_column_major_slice(y, y.len(), 1);
            let h = ridge_lstsq(f.as_ref(), yv);
            (0..h.nrows()).map(|k| h[(k, 0)]).collect()
        }
        Err(_) => vec![c64::new(0.0, 0.0); paths.len()],
    };
    let fit = per_symbol_fit(cfg, y, x, &paths, th0.cos(), sy);
    let threshold = super::verdict::detection_threshold(
        cfg.n_sub * cfg.n_rx,
        n_paths_total,
        n_paths_total * cfg.n_sym,
        super::verdict::DETECTION_PFA,
    );
    let (converged, reason) = super::verdict::judge(
        cfg,
        x,
        threshold,
        &fit,
        params.noise_variance,
        [q.x, q.y, res.speed],
        gains[0],
        (true, "closed form (no iteration)"),
    );
    // back to the caller's units: y = s_y y_s and x = s_x x_s, so h = h_s s_y / s_x
    let ratio = if sy == 0.0 { 0.0 } else { sy / sx };
    let gains = if ratio == 1.0 {
        gains
    } else {
        gains.iter().map(|g| g * ratio).collect()
    };
    Ok(SubspaceEstimate {
        position: [q.x, q.y],
        speed: res.speed,
        aoa: th0,
        tau0: l0 / cfg.c,
        paths,
        gains,
        converged,
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ArrayFrame;
    use crate::testing::{beam_x, paper_cfg};

    #[test]
    fn mapping_round_trips() {
        let cfg = paper_cfg(8, 8);
        let map = Mapping::new(&cfg, (0.0, cfg.c / cfg.subcarrier_spacing_hz));
        for &(l, th) in &[(40.0, 0.3f64), (100.0, 2.0), (383.0, 1.5)] {
            let h = Harmonic {
                alpha: map.alpha(l, th.cos()),
                beta: map.beta(th.cos()),
            };
            let (l2, th2) = map.path(h);
            assert!(
                (l - l2).abs() < 1e-9 && (th - th2).abs() < 1e-12,
                "{l} {l2} {th} {th2}"
            );
        }
    }

    #[test]
    fn smoothing_only_when_the_paths_need_it() {
        let cfg = paper_cfg(8, 8);
        let x = beam_x(&cfg, 1.0, 1);
        let y = vec![c64::new(1.0, 0.0); cfg.rows()];
        let sizes = |d: usize, p: &SubspaceParams| {
            let c = check(&cfg, &y, &x, d, p, &crate::locate::music::MUSIC).unwrap();
            (c.ln, c.lr)
        };
        let auto = SubspaceParams::default();
        assert_eq!(sizes(1, &auto), (10, 8), "one path: the whole aperture");
        let esprit_sizes = check(&cfg, &y, &x, 1, &auto, &crate::locate::esprit::ESPRIT).unwrap();
        assert_eq!(
            (esprit_sizes.ln, esprit_sizes.lr),
            (6, 5),
            "ESPRIT smooths by default"
        );
        assert_eq!(sizes(3, &auto), (6, 5), "K + 1 = 3: N/2 + 1 sub-arrays");
        let on = SubspaceParams {
            smoothing: Some(true),
            ..SubspaceParams::default()
        };
        assert_eq!(sizes(1, &on), (6, 5));
        let off = SubspaceParams {
            smoothing: Some(false),
            ..SubspaceParams::default()
        };
        assert_eq!(sizes(2, &off), (10, 8));
        // the whole array, forward–backward averaged, separates at most 2 coherent paths
        assert_eq!(
            check(&cfg, &y, &x, 3, &off, &crate::locate::music::MUSIC)
                .unwrap_err()
                .argument(),
            "n_paths_total"
        );
        // a given sub-array size means smoothing; with smoothing off it is a contradiction
        let sized = SubspaceParams {
            subarray_rx: Some(4),
            ..SubspaceParams::default()
        };
        assert_eq!(sizes(1, &sized), (6, 4));
        let both = SubspaceParams {
            smoothing: Some(false),
            ..sized
        };
        assert_eq!(
            check(&cfg, &y, &x, 1, &both, &crate::locate::music::MUSIC)
                .unwrap_err()
                .argument(),
            "smoothing"
        );
    }

    #[test]
    fn a_single_noise_free_path_is_exact_with_and_without_smoothing() {
        for (nt, nr) in [(8, 8), (4, 4)] {
            let cfg = paper_cfg(nt, nr);
            let phi = 63f64.to_radians();
            let x = beam_x(&cfg, phi + 0.05, 3);
            let q = ArrayFrame::default().point(27.0, phi);
            let y = crate::echo::echo(&cfg, &x, &[q.x, q.y, 6.0], &[c64::new(1e-3, 5e-4)]).unwrap();
            for smoothing in [None, Some(true), Some(false)] {
                let params = SubspaceParams {
                    smoothing,
                    ..SubspaceParams::default()
                };
                for (name, est) in [
                    (
                        "music",
                        crate::locate::MUSIC
                            .estimate(&cfg, &y, &x, 1, &params)
                            .unwrap(),
                    ),
                    (
                        "esprit",
                        crate::locate::ESPRIT
                            .estimate(&cfg, &y, &x, 1, &params)
                            .unwrap(),
                    ),
                ] {
                    let e =
                        ((est.position[0] - q.x).powi(2) + (est.position[1] - q.y).powi(2)).sqrt();
                    assert!(e < 1e-6, "{name} {nt}+{nr} {smoothing:?}: {e}");
                }
            }
        }
    }

    #[test]
    fn coarse_scan_finds_the_direction() {
        let cfg = paper_cfg(8, 8);
        let phi = 50f64.to_radians();
        let x = beam_x(&cfg, phi + 0.05, 2);
        let q = ArrayFrame::default().point(20.0, phi);
        let y = crate::echo::echo(&cfg, &x, &[q.x, q.y, 3.0], &[c64::new(1.0, 0.5)]).unwrap();
        let c = coarse_cos(&cfg, &y, &x, &SubspaceParams::default());
        assert!((c.acos() - phi).abs() < 1e-3, "{}", c.acos());
    }
}

//! Algorithm 1: alternating least squares on the equivalent channel (eq. 26) and damped
//! Gauss–Newton steps on the state p = (Q_UE, v_UE, ρ) (eqs. 28–36, docs/model.md §4, D2).
//!
//! Each iteration solves ĥ = argmin ‖y − F(p) h‖ (a (K+1)-column least squares), then
//! takes a Levenberg–Marquardt step on p with the analytic Jacobian J = ∂(F(p) ĥ)/∂p. The
//! Jacobian is projected onto the orthogonal complement of range F(p) (Kaufman's variable
//! projection), so that the step accounts for ĥ being re-solved at the new p; without it the
//! alternation converges only linearly. A step is accepted only if the cost falls.
//!
//! The fit works on the structured (Gram) form of [`crate::locate::structured`]: FᴴF, Fᴴy and
//! the projected normal equations come from the Kronecker structure of F without forming F or
//! J. The dense QR least squares [`least_squares`] is kept as the reference it is tested
//! against.
use crate::c64;
use crate::cancel::Cancel;
use crate::echo::FrameConfig;
use crate::error::CoreError;
use crate::locate::structured::{cholesky, cholesky_solve, Frame, Point, Scratch};
use faer::Mat;
use nalgebra::Vector2;

/// The largest `max_iter` accepted (docs/model.md §4, *Stop*): a fit that needs more damped
/// attempts than this is not converging, and 10⁵ attempts already take seconds on a large frame.
pub const MAX_ITER: usize = 100_000;

/// Tuning of the Gauss–Newton / Levenberg–Marquardt iteration.
#[derive(Debug, Clone)]
pub struct GnParams {
    /// N_ite, the most iterations (accepted or rejected steps), 1..=[`MAX_ITER`].
    pub max_iter: usize,
    /// Stop when an accepted step lowers the cost by less than `tol` relative.
    pub tol: f64,
    /// Stop when the step is below `step_tol` in every parameter, relative to its scale.
    pub step_tol: f64,
    /// Initial Marquardt damping μ (relative to diag(JᵀJ)).
    pub damping: f64,
    /// Longest admissible excess IDR path length L_k − 2‖Q_UE − Q_BS‖ (m). Buildings inside a
    /// cell of radius R give at most 2R; without the bound an IDR path can alias by the
    /// unambiguous length c/Δf (384 m for the paper) and the fit wanders.
    pub max_excess_length: f64,
    /// The scene's UE region (docs/model.md §2), or None for an unconstrained fit. With a region every
    /// trial state is projected into it before it is evaluated (docs/model.md §4 step 2).
    pub region: Option<Region>,
    /// Polled before every damped attempt: once set, the fit stops with
    /// [`StopReason::Interrupted`] (Ctrl-C during a long fit, docs/model.md §7).
    pub cancel: Cancel,
}

/// The feasible region of the scene (docs/model.md §2, §4 step 2): the UE at a range in
/// [d_min, d_max] and an angle in [angle_min, angle_max] from the array axis, in front of the
/// array; the buildings, and so the IDR arrival angles, in the same angle sector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    pub d_min: f64,
    pub d_max: f64,
    pub angle_min: f64,
    pub angle_max: f64,
}

/// Projected states sit this far inside the region (rad in angle, relative in range).
const INSIDE: f64 = 1e-10;

/// An IDR length this close (m) to its upper bound counts as on the bound.
pub const LENGTH_MARGIN: f64 = 1.0;

/// Which constraints a state touches (see [`Region::touches`]).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Touches {
    /// The DR angle at an end of the sector.
    pub dr_angle: bool,
    /// The UE range at d_min or d_max.
    pub dr_range: bool,
    /// Per IDR path: its angle at an end of the sector, or its length at a bound of the
    /// validity rule.
    pub idr: Vec<bool>,
}

impl Touches {
    pub fn dr(&self) -> bool {
        self.dr_angle || self.dr_range
    }
    pub fn any(&self) -> bool {
        self.dr() || self.idr.iter().any(|&b| b)
    }
}

impl Region {
    pub fn validate(&self) -> Result<(), CoreError> {
        let ok = [
            ("d_min", self.d_min.is_finite() && self.d_min > 0.0),
            ("d_max", self.d_max > self.d_min && !self.d_max.is_nan()),
            (
                "angle_min",
                self.angle_min > 0.0 && self.angle_min < std::f64::consts::PI,
            ),
            (
                "angle_max",
                self.angle_max > self.angle_min && self.angle_max < std::f64::consts::PI,
            ),
        ];
        for (name, good) in ok {
            if !good {
                return Err(CoreError::invalid(
                    name,
                    format!("invalid feasible region {self:?}"),
                ));
            }
        }
        Ok(())
    }

    /// Projects p into the region, in place: a UE behind the array is mirrored in front of it
    /// (a ULA sees only cos φ and the range: F(p) is unchanged), then its range and angle are
    /// clamped; the IDR angles (F depends on them through cos θ_k only) are folded into [0, π]
    /// and clamped to the sector. IDR lengths are left to [`valid_state`].
    pub fn project(&self, cfg: &FrameConfig, p: &mut [f64]) {
        let k = (p.len() - 3) / 2;
        let q = Vector2::new(p[0], p[1]);
        let los = cfg.frame.line_of_sight(q);
        if los.distance > 0.0 && los.distance.is_finite() {
            let angle = los.cos.clamp(-1.0, 1.0).acos();
            // a hair inside the bounds, so that round-off never puts a returned estimate outside
            let (a, d) = (
                angle.clamp(self.angle_min + INSIDE, self.angle_max - INSIDE),
                los.distance
                    .clamp(self.d_min * (1.0 + INSIDE), self.d_max * (1.0 - INSIDE)),
            );
            if a != angle || d != los.distance || cfg.frame.depth(q) <= 0.0 {
                let qp = cfg.frame.point(d, a);
                p[0] = qp.x;
                p[1] = qp.y;
            }
        }
        for t in &mut p[3..3 + k] {
            let folded = t.cos().clamp(-1.0, 1.0).acos();
            *t = folded.clamp(self.angle_min + INSIDE, self.angle_max - INSIDE);
        }
    }

    /// The free directions of a Levenberg–Marquardt step at p (docs/model.md §4 step 2, active set):
    /// a bound is active when p is on it and the descent direction b = Re(J_⊥ᴴ r) points out
    /// of the region; the UE then moves only along the boundary (both bounds: it stays), an IDR
    /// angle on an active bound stays. Returns the np × n_free basis (column-major) and n_free,
    /// or None when no bound is active. Without it a projected step that is pulled outwards
    /// creeps along the boundary (the Hessian couples the UE to the other parameters).
    pub fn free_basis(&self, cfg: &FrameConfig, p: &[f64], b: &[f64]) -> Option<(Vec<f64>, usize)> {
        let np = p.len();
        let k = (np - 3) / 2;
        let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        let angle = los.cos.clamp(-1.0, 1.0).acos();
        let at = |v: f64, bound: f64| (v - bound).abs() <= 1e-9 * (1.0 + bound.abs());
        let r_hat = los.d_distance;
        let e_th = cfg.frame.axis * (-angle.sin()) + cfg.frame.normal() * angle.cos();
        let bq = Vector2::new(b[0], b[1]);
        let mut normals = Vec::new();
        for (on, n) in [
            (at(los.distance, self.d_max), r_hat),
            (at(los.distance, self.d_min), -r_hat),
            (at(angle, self.angle_max), e_th),
            (at(angle, self.angle_min), -e_th),
        ] {
            if on && bq.dot(&n) > 0.0 {
                normals.push(n);
            }
        }
        let fixed: Vec<bool> = (0..k)
            .map(|j| {
                let t = p[3 + j];
                at(t, self.angle_max) && b[3 + j] > 0.0 || at(t, self.angle_min) && b[3 + j] < 0.0
            })
            .collect();
        if normals.is_empty() && !fixed.iter().any(|&f| f) {
            return None;
        }
        let mut cols: Vec<Vec<f64>> = Vec::new();
        let unit = |i: usize| {
            let mut c = vec![0.0; np];
            c[i] = 1.0;
            c
        };
        match normals.len() {
            0 => {
                cols.push(unit(0));
                cols.push(unit(1));
            }
            1 => {
                let mut c = vec![0.0; np];
                c[0] = -normals[0].y;
                c[1] = normals[0].x;
                cols.push(c);
            }
            _ => {}
        }
        for i in 2..np {
            if !(3..3 + k).contains(&i) || !fixed[i - 3] {
                cols.push(unit(i));
            }
        }
        let nf = cols.len();
        Some((cols.concat(), nf))
    }

    /// Which constraints p touches: the UE range and the angles to 1e-9 relative (projected
    /// states sit exactly on them), an IDR length within [`LENGTH_MARGIN`] of its upper bound
    /// (that bound rejects steps instead of projecting them, so a fit only approaches it).
    pub fn touches(&self, cfg: &FrameConfig, p: &[f64], max_excess: f64) -> Touches {
        let k = (p.len() - 3) / 2;
        let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        let angle = los.cos.clamp(-1.0, 1.0).acos();
        let at = |v: f64, b: f64| (v - b).abs() <= 1e-9 * (1.0 + b.abs());
        let at_end = |a: f64| at(a, self.angle_min) || at(a, self.angle_max);
        let l0 = 2.0 * los.distance;
        Touches {
            dr_angle: at_end(angle),
            dr_range: at(los.distance, self.d_min) || at(los.distance, self.d_max),
            idr: (0..k)
                .map(|j| {
                    let l = p[3 + k + j];
                    at_end(p[3 + j]) || l - l0 >= max_excess - LENGTH_MARGIN
                })
                .collect(),
        }
    }
}

impl Default for GnParams {
    fn default() -> Self {
        GnParams {
            max_iter: 200,
            tol: 1e-12,
            step_tol: 1e-12,
            damping: 1e-3,
            max_excess_length: f64::INFINITY,
            region: None,
            cancel: Cancel::new(),
        }
    }
}

impl GnParams {
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(1..=MAX_ITER).contains(&self.max_iter) {
            return Err(CoreError::invalid(
                "max_iter",
                format!("must be in [1, {MAX_ITER}], got {}", self.max_iter),
            ));
        }
        for (name, v) in [
            ("tol", self.tol),
            ("step_tol", self.step_tol),
            ("damping", self.damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(CoreError::invalid(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if self.max_excess_length.is_nan() || self.max_excess_length <= 0.0 {
            return Err(CoreError::invalid(
                "max_excess_length",
                format!("must be > 0, got {}", self.max_excess_length),
            ));
        }
        if let Some(r) = &self.region {
            r.validate()?;
        }
        Ok(())
    }
}

/// Why the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The relative cost change of an accepted step fell below `tol`.
    CostChange,
    /// The step fell below `step_tol`.
    SmallStep,
    /// The residual vanished (a noise-free fit).
    ExactFit,
    /// No damped step lowers the cost any more (a local minimum to working precision).
    NoDescent,
    /// `max_iter` reached first.
    MaxIter,
    /// F(p) lost column rank (two paths merged) or the state left the valid half-plane at start.
    Degenerate,
    /// The settings' [`Cancel`] token was set (a signal); the state is the last accepted one.
    Interrupted,
}

impl StopReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::CostChange => "relative cost change below tol",
            StopReason::SmallStep => "step below step_tol",
            StopReason::ExactFit => "exact fit (residual vanished)",
            StopReason::NoDescent => "no damped step lowers the cost",
            StopReason::MaxIter => "max_iter reached",
            StopReason::Degenerate => "degenerate start (rank-deficient F or invalid state)",
            StopReason::Interrupted => "interrupted",
        }
    }
    pub fn converged(&self) -> bool {
        !matches!(
            self,
            StopReason::MaxIter | StopReason::Degenerate | StopReason::Interrupted
        )
    }
}

/// The result of one fit.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The fitted state p̂ = (x, y, v, θ_1..θ_K, L_1..L_K).
    pub p: Vec<f64>,
    /// The least-squares gains ĥ(p̂) of eq. (26), K + 1 of them (the DR first).
    pub h: Vec<c64>,
    /// Final cost ‖y − F(p̂) ĥ‖².
    pub cost: f64,
    pub iterations: usize,
    pub reason: StopReason,
}

/// Least squares of y on the columns of F: ĥ, the residual and the thin Q factor.
pub struct LsFit {
    pub h: Vec<c64>,
    pub resid: Vec<c64>,
    pub cost: f64,
    pub q: Mat<c64>,
}

/// ĥ = argmin ‖y − F h‖² by a thin QR of the dense F (eq. 26); None if F is numerically
/// rank-deficient (an R pivot below 1e-10 × the largest — a QR resolves that; the structured
/// fit uses [`crate::locate::structured::RANK_TOL`] = 1e-7). The reference for the structured
/// least squares the fit uses.
pub fn least_squares(f: &Mat<c64>, y: &[c64]) -> Option<LsFit> {
    let (rows, cols) = (f.nrows(), f.ncols());
    let qr = f.qr();
    let r = qr.thin_R();
    let dmax = (0..cols).map(|i| r[(i, i)].norm()).fold(0.0, f64::max);
    if dmax.is_nan() || dmax <= 0.0 || (0..cols).any(|i| r[(i, i)].norm() <= 1e-10 * dmax) {
        return None;
    }
    let q = qr.compute_thin_Q();
    // coefficients c = Q^H y, residual y − Q c, ĥ = R^{-1} c
    let ym = Mat::<c64>::from_fn(rows, 1, |i, _| y[i]);
    let cm = q.adjoint() * &ym;
    let rm = &ym - &q * &cm;
    let c: Vec<c64> = (0..cols).map(|j| cm[(j, 0)]).collect();
    let resid: Vec<c64> = (0..rows).map(|i| rm[(i, 0)]).collect();
    let mut h = c.clone();
    for i in (0..cols).rev() {
        let mut s = h[i];
        for j in i + 1..cols {
            s -= r[(i, j)] * h[j];
        }
        h[i] = s / r[(i, i)];
    }
    let cost = resid.iter().map(|z| z.norm_sqr()).sum();
    Some(LsFit { h, resid, cost, q })
}

/// Is the state physical: the UE strictly in front of the array and every IDR path at least as
/// long as the DR round trip (the triangle inequality of docs/model.md §2: the DR is the first path)
/// and at most `max_excess` longer?
pub fn valid_state(cfg: &FrameConfig, p: &[f64], max_excess: f64) -> bool {
    let k = (p.len() - 3) / 2;
    let l0 = dr_round_trip(cfg, p);
    cfg.frame.depth(Vector2::new(p[0], p[1])) > 0.0
        && p[3 + k..].iter().all(|&l| l >= l0 && l - l0 <= max_excess)
}

/// The DR round trip 2‖Q_UE − Q_BS‖ of `p`, the IDR lengths' lower bound: one expression for
/// the test ([`valid_state`]) and the projection (`project_lengths`), so that a projected
/// length passes the test exactly.
pub(crate) fn dr_round_trip(cfg: &FrameConfig, p: &[f64]) -> f64 {
    2.0 * (Vector2::new(p[0], p[1]) - cfg.frame.origin).norm()
}

/// The IDR lengths of `p` this close (m, relative to the DR round trip) to their lower bound
/// L_k = 2‖Q_UE − Q_BS‖ count as on it.
const LENGTH_ON_BOUND: f64 = 1e-9;

/// The free directions of a Levenberg–Marquardt step at p (docs/model.md §4 step 2, active
/// set): those of the region ([`Region::free_basis`], when there is one) and those of the IDR
/// lengths' lower bound L_k ≥ 2‖Q_UE − Q_BS‖. A `held` length (on that bound, with the descent
/// direction or the step pushing it below: [`lengths_pushed_below`]) moves with the DR round
/// trip (ΔL_k = 2 r̂·ΔQ_UE, the bound's tangent) instead of freely. Without it every step that
/// crosses the bound is rejected and the damping shrinks the step until it lands inside: a
/// fit whose optimum is on the bound (an IDR path merging with the DR, as after a DR ↔ IDR
/// exchange) creeps towards it by one accepted step in two. Returns the np × n_free basis
/// (column-major) and n_free, or None when no bound is active.
pub fn free_basis(
    cfg: &FrameConfig,
    region: Option<&Region>,
    p: &[f64],
    b: &[f64],
    held: &[bool],
) -> Option<(Vec<f64>, usize)> {
    let np = p.len();
    let k = (np - 3) / 2;
    let r_hat = cfg.frame.line_of_sight(Vector2::new(p[0], p[1])).d_distance;
    let on_length: Vec<usize> = (0..k).filter(|&j| held[j]).collect();
    let from_region = region.and_then(|r| r.free_basis(cfg, p, b));
    if on_length.is_empty() {
        return from_region;
    }
    let (mut cols, nf) = from_region.unwrap_or_else(|| {
        let mut eye = vec![0.0; np * np];
        for i in 0..np {
            eye[i * np + i] = 1.0;
        }
        (eye, np)
    });
    let mut out = Vec::with_capacity(np * nf);
    for c in cols.chunks_mut(np) {
        if on_length.iter().any(|&j| c[3 + k + j] != 0.0) {
            continue; // the length's own direction: it follows the UE instead
        }
        let dl = 2.0 * (r_hat.x * c[0] + r_hat.y * c[1]);
        for &j in &on_length {
            c[3 + k + j] = dl;
        }
        out.extend_from_slice(c);
    }
    let n = out.len() / np;
    Some((out, n))
}

/// Per IDR path: its length is on the lower bound L_k = 2‖Q_UE − Q_BS‖ (to 10⁻⁹ relative) and
/// the direction `d` (a descent direction or a step) takes it below, i.e. along the bound's
/// inward normal (−2 r̂, 0, …, e_{L_k}) d is negative; paths already `held` are not reported.
pub fn lengths_pushed_below(
    cfg: &FrameConfig,
    p: &[f64],
    d: &[f64],
    held: Option<&[bool]>,
) -> Vec<bool> {
    let k = (p.len() - 3) / 2;
    let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
    let (l0, r_hat) = (2.0 * los.distance, los.d_distance);
    (0..k)
        .map(|j| {
            !held.is_some_and(|h| h[j])
                && p[3 + k + j] - l0 <= LENGTH_ON_BOUND * (1.0 + l0)
                && d[3 + k + j] - 2.0 * (r_hat.x * d[0] + r_hat.y * d[1]) < 0.0
        })
        .collect()
}

/// Raises every IDR length of `p` below the DR round trip 2‖Q_UE − Q_BS‖ onto it (the
/// projection of a trial state onto the lengths' lower bound, docs/model.md §4 step 2).
fn project_lengths(cfg: &FrameConfig, p: &mut [f64]) {
    let k = (p.len() - 3) / 2;
    let l0 = dr_round_trip(cfg, p);
    for l in &mut p[3 + k..] {
        if *l < l0 {
            *l = l0;
        }
    }
}

/// The structured least-squares fit at p; None when p is not physical or F(p) is
/// rank-deficient.
pub fn evaluate(fr: &Frame, p: &[f64], max_excess: f64) -> Option<Point> {
    if !valid_state(fr.cfg, p, max_excess) {
        return None;
    }
    fr.point(p)
}

/// Algorithm 1 from the initial state `p0`.
pub fn fit(
    cfg: &FrameConfig,
    x: &[c64],
    y: &[c64],
    p0: &[f64],
    params: &GnParams,
) -> Result<Fit, CoreError> {
    Ok(fit_frame(
        &checked_frame(cfg, x, y, p0, params)?,
        p0,
        params,
    ))
}

/// The frame of a fit from `p0` once its inputs pass the checks of [`fit`]: `params` valid,
/// `p0` finite of length 3 + 2K, `x` and `y` of the frame's shapes and finite.
pub fn checked_frame<'a>(
    cfg: &'a FrameConfig,
    x: &'a [c64],
    y: &'a [c64],
    p0: &[f64],
    params: &GnParams,
) -> Result<Frame<'a>, CoreError> {
    params.validate()?;
    cfg.check_inputs(x, p0)?;
    cfg.check_frame(x, y)?;
    Ok(Frame::new(cfg, x, y))
}

/// Algorithm 1 on a frame whose inputs are checked: `p0` finite, of length 3 + 2K, and
/// `params` valid.
pub fn fit_frame(fr: &Frame, p0: &[f64], params: &GnParams) -> Fit {
    let k = (p0.len() - 3) / 2;
    let np = 3 + 2 * k;
    let ynorm = fr.ynorm;
    let max_excess = params.max_excess_length;
    let mut ws = Scratch::new(k);
    let mut p = p0.to_vec();
    if let Some(r) = &params.region {
        r.project(fr.cfg, &mut p);
    }
    let mut cur = Point::default();
    if !(valid_state(fr.cfg, &p, max_excess) && fr.point_into(&p, &mut cur, &mut ws)) {
        return Fit {
            p,
            h: vec![c64::new(0.0, 0.0); k + 1],
            cost: ynorm,
            iterations: 0,
            reason: StopReason::Degenerate,
        };
    }
    let mut next = Point::default();
    let (mut a, mut b) = (vec![0.0; np * np], vec![0.0; np]);
    let (mut damped, mut step) = (vec![0.0; np * np], vec![0.0; np]);
    let (mut ared, mut bred, mut kappa) = (Vec::new(), Vec::new(), vec![0.0; np]);
    let mut trial = vec![0.0; np];
    let mut mu = params.damping;
    let mut iterations = 0;
    let reason = loop {
        if cur.cost <= 1e-28 * ynorm || ynorm == 0.0 {
            break StopReason::ExactFit;
        }
        if iterations >= params.max_iter {
            break StopReason::MaxIter;
        }
        // variable-projection normal equations A = Re(J_⊥ᴴ J_⊥), b = Re(J_⊥ᴴ r)
        fr.normal_equations_into(&cur, &mut ws, &mut a, &mut b);
        // on an active bound: the normal equations of the free directions only. A length on
        // its lower bound is active when the descent direction b or the step itself pushes it
        // below (the step can, through the Hessian's coupling, where b does not): then the
        // step is solved again with it held on the bound (at most K times).
        let mut held = lengths_pushed_below(fr.cfg, &p, &b, None);
        let mut accepted = None;
        let mut interrupted = false;
        'active: loop {
            let basis = free_basis(fr.cfg, params.region.as_ref(), &p, &b, &held);
            let (aa, bb, n) = match &basis {
                None => (&a, &b, np),
                Some((pm, nf)) => {
                    let nf = *nf;
                    ared.clear();
                    bred.clear();
                    for j in 0..nf {
                        for i in 0..nf {
                            let mut v = 0.0;
                            for r in 0..np {
                                let pri = pm[i * np + r];
                                if pri != 0.0 {
                                    for c in 0..np {
                                        v += pri * a[c * np + r] * pm[j * np + c];
                                    }
                                }
                            }
                            ared.push(v);
                        }
                    }
                    for i in 0..nf {
                        bred.push((0..np).map(|r| pm[i * np + r] * b[r]).sum());
                    }
                    (&ared, &bred, nf)
                }
            };
            let dmax = (0..n).map(|i| aa[i * n + i]).fold(0.0, f64::max);
            let floor = 1e-14 * dmax.max(f64::MIN_POSITIVE);
            while iterations < params.max_iter {
                if params.cancel.is_cancelled() {
                    interrupted = true;
                    break;
                }
                iterations += 1;
                // (A + μ diag A) κ = b by a faer Cholesky
                damped.clear();
                damped.extend_from_slice(&aa[..n * n]);
                for i in 0..n {
                    damped[i * n + i] += mu * aa[i * n + i].max(floor) + floor;
                }
                if !cholesky(&mut damped, n, ws.real_buffer(k)) {
                    mu = (mu * 10.0).max(1e-12);
                    continue;
                }
                kappa.clear();
                kappa.extend_from_slice(&bb[..n]);
                cholesky_solve(&damped, n, &mut kappa, 1);
                match &basis {
                    None => step.copy_from_slice(&kappa),
                    Some((pm, nf)) => {
                        for (r, st) in step.iter_mut().enumerate() {
                            *st = (0..*nf).map(|i| pm[i * np + r] * kappa[i]).sum();
                        }
                    }
                }
                let pushed = lengths_pushed_below(fr.cfg, &p, &step, Some(&held));
                if pushed.iter().any(|&x| x) {
                    // not an attempt: the same damping, solved with those lengths held
                    iterations -= 1;
                    for (h, x) in held.iter_mut().zip(&pushed) {
                        *h |= *x;
                    }
                    continue 'active;
                }
                for i in 0..np {
                    trial[i] = p[i] + step[i];
                }
                if trial.iter().all(|v| v.is_finite()) {
                    if let Some(r) = &params.region {
                        r.project(fr.cfg, &mut trial);
                    }
                    project_lengths(fr.cfg, &mut trial);
                }
                // the step actually taken (after the projection)
                let small = (0..np)
                    .all(|i| (trial[i] - p[i]).abs() <= params.step_tol * (1.0 + p[i].abs()));
                let ok = trial.iter().all(|v| v.is_finite())
                    && valid_state(fr.cfg, &trial, max_excess)
                    && fr.point_into(&trial, &mut next, &mut ws);
                if ok && next.cost < cur.cost {
                    mu = (mu / 3.0).max(1e-15);
                    accepted = Some(small);
                    break;
                }
                if small {
                    accepted = None;
                    break;
                }
                mu = if mu < 1e-12 { 1e-6 } else { mu * 4.0 };
                if mu > 1e12 {
                    break;
                }
            }
            break;
        }
        match accepted {
            Some(small) => {
                let rel = (cur.cost - next.cost) / cur.cost;
                std::mem::swap(&mut p, &mut trial);
                std::mem::swap(&mut cur, &mut next);
                if small {
                    break StopReason::SmallStep;
                }
                if rel < params.tol {
                    break StopReason::CostChange;
                }
            }
            None if interrupted => break StopReason::Interrupted,
            None if iterations >= params.max_iter => break StopReason::MaxIter,
            None => break StopReason::NoDescent,
        }
    };
    // F depends on the IDR angles only through cos θ_k: fold them into [0, π] (the fit may pass
    // through endfire on the way)
    for t in &mut p[3..3 + k] {
        *t = t.cos().clamp(-1.0, 1.0).acos();
    }
    Fit {
        p,
        h: cur.h,
        cost: cur.cost,
        iterations,
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo;
    use crate::testing::{paper_cfg, test_frame, test_state, test_x, TestFrame};

    #[test]
    fn max_iter_is_capped_and_a_set_token_stops_the_fit() {
        let TestFrame { cfg, x, p, y, .. } = test_frame(8, 5);
        let mut p0 = p.clone();
        p0[0] += 0.4;
        for (max_iter, ok) in [
            (0, false),
            (1, true),
            (MAX_ITER, true),
            (MAX_ITER + 1, false),
        ] {
            let gn = GnParams {
                max_iter,
                ..GnParams::default()
            };
            match gn.validate() {
                Ok(()) => assert!(ok, "{max_iter}"),
                Err(e) => assert!(!ok && e.argument() == "max_iter", "{max_iter}: {e}"),
            }
        }
        // A cancelled token: no attempt is made, and the fit is not converged.
        let gn = GnParams::default();
        gn.cancel.cancel();
        let f = fit(&cfg, &x, &y, &p0, &gn).unwrap();
        assert_eq!((f.reason, f.iterations), (StopReason::Interrupted, 0));
        assert!(!f.reason.converged());
        assert_eq!(f.p[..3], p0[..3]);
        // The clone of a token shares it.
        let other = GnParams::default();
        let copy = other.clone();
        other.cancel.cancel();
        assert!(copy.cancel.is_cancelled());
    }

    #[test]
    fn recovers_noise_free_state_from_nearby_start() {
        let TestFrame { cfg, x, p, h, y } = test_frame(8, 5);
        let mut p0 = p.clone();
        p0[0] += 0.4;
        p0[1] -= 0.3;
        p0[2] += 1.5;
        p0[3] += 0.02;
        p0[4] -= 0.02;
        p0[5] += 1.0;
        p0[6] -= 1.0;
        let fit = fit(&cfg, &x, &y, &p0, &GnParams::default()).unwrap();
        assert!(fit.reason.converged(), "{:?}", fit.reason);
        for i in 0..p.len() {
            assert!(
                (fit.p[i] - p[i]).abs() < 1e-7,
                "param {i}: {} vs {}",
                fit.p[i],
                p[i]
            );
        }
        for i in 0..h.len() {
            assert!((fit.h[i] - h[i]).norm() < 1e-9 * h[0].norm());
        }
    }

    use crate::testing::paper_region as sector;

    #[test]
    fn projection_lands_inside_and_keeps_feasible_states() {
        let cfg = paper_cfg(8, 8);
        let r = sector();
        let f = cfg.frame;
        // (range, angle, behind the array?) → expected (range, angle) after projection
        let cases = [
            (60.0, 40f64, false, 50.0, 40f64),
            (3.0, 40.0, false, 5.0, 40.0),
            (30.0, 5.0, false, 30.0, 10.0),
            (30.0, 175.0, false, 30.0, 170.0),
            (30.0, 60.0, true, 30.0, 60.0),
            (70.0, 178.0, false, 50.0, 170.0),
        ];
        for (d, a, behind, d_want, a_want) in cases {
            let mut q = f.point(d, a.to_radians());
            if behind {
                q.y = -q.y;
            }
            // IDR angles at 1.1° and 177.6°, clamped to the sector
            let mut p = vec![q.x, q.y, 3.0, 0.02, 3.1, 100.0, 120.0];
            r.project(&cfg, &mut p);
            let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
            let ang = los.cos.acos();
            assert!(cfg.frame.depth(Vector2::new(p[0], p[1])) > 0.0);
            assert!(
                (los.distance - d_want).abs() < 1e-6,
                "{d} {a}: {}",
                los.distance
            );
            assert!((ang - a_want.to_radians()).abs() < 1e-6, "{d} {a}: {ang}");
            // strictly inside, whatever the round-off
            assert!(los.distance >= r.d_min && los.distance <= r.d_max);
            assert!(ang >= r.angle_min && ang <= r.angle_max);
            assert!(p[3] >= r.angle_min && p[4] <= r.angle_max);
            assert_eq!(p[2], 3.0);
            assert_eq!(&p[5..], &[100.0, 120.0]);
        }
        // an interior state is left alone, bit for bit
        let (p0, _) = test_state();
        let mut p = p0.clone();
        r.project(&cfg, &mut p);
        assert_eq!(p, p0);
    }

    #[test]
    fn touches_and_free_basis_follow_the_active_bounds() {
        let cfg = paper_cfg(8, 8);
        let r = sector();
        let q = cfg.frame.point(50.0, 60f64.to_radians());
        let mut p = vec![q.x, q.y, 1.0, 1.0, 170f64.to_radians(), 120.0, 130.0];
        r.project(&cfg, &mut p);
        let t = r.touches(&cfg, &p, 1e9);
        assert!(t.dr_range && !t.dr_angle && t.idr == vec![false, true] && t.dr() && t.any());
        // the IDR length bound counts within LENGTH_MARGIN
        let l0 = 2.0 * cfg.frame.line_of_sight(Vector2::new(p[0], p[1])).distance;
        assert!(r.touches(&cfg, &p, p[6] - l0 + 0.5).idr[1]);
        // descent pulling outwards on both: the UE moves along the circle, θ_2 is held
        let rhat = Vector2::new(p[0], p[1]).normalize();
        let b = vec![rhat.x, rhat.y, 0.3, 0.1, 0.2, 0.0, 0.0];
        let (basis, nf) = r.free_basis(&cfg, &p, &b).unwrap();
        assert_eq!(nf, 5);
        let n = p.len();
        let t0 = &basis[..n];
        assert!(
            (t0[0] * rhat.x + t0[1] * rhat.y).abs() < 1e-12 && t0[2..].iter().all(|&v| v == 0.0)
        );
        for (c, i) in [(1, 2), (2, 3), (3, 5), (4, 6)] {
            let col = &basis[c * n..(c + 1) * n];
            assert!(col
                .iter()
                .enumerate()
                .all(|(j, &v)| v == if j == i { 1.0 } else { 0.0 }));
        }
        // descent pointing inwards: nothing is active
        let b_in = vec![-rhat.x, -rhat.y, 0.3, 0.1, -0.2, 0.0, 0.0];
        assert!(r.free_basis(&cfg, &p, &b_in).is_none());
    }

    #[test]
    fn a_fit_confined_to_the_region_stops_on_its_boundary() {
        // The noise-free UE sits at 52 m, outside a cell of 50 m: the confined fit ends on the
        // circle d = 50 m near the UE's angle (the KKT point), converged, not at max_iter.
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 4);
        let q = cfg.frame.point(52.0, 70f64.to_radians());
        let p = vec![q.x, q.y, 5.0];
        let h = vec![c64::new(1e-3, 2e-4)];
        let y = echo::echo(&cfg, &x, &p, &h).unwrap();
        let gn = GnParams {
            region: Some(sector()),
            ..GnParams::default()
        };
        let q0 = cfg.frame.point(45.0, 72f64.to_radians());
        let f = fit(&cfg, &x, &y, &[q0.x, q0.y, 4.0], &gn).unwrap();
        let los = cfg.frame.line_of_sight(Vector2::new(f.p[0], f.p[1]));
        assert!(
            f.reason.converged(),
            "{:?} after {}",
            f.reason,
            f.iterations
        );
        assert!(
            los.distance <= 50.0 && los.distance > 50.0 - 1e-6,
            "{}",
            los.distance
        );
        // near the UE's angle (the range mismatch moves the constrained optimum by ~0.1°)
        assert!(
            (los.cos.acos() - 70f64.to_radians()).abs() < 5e-3,
            "{}",
            los.cos.acos()
        );
        assert!(sector().touches(&cfg, &f.p, f64::INFINITY).dr_range);
        // unconstrained it recovers the UE exactly
        let free = fit(&cfg, &x, &y, &[q0.x, q0.y, 4.0], &GnParams::default()).unwrap();
        assert!((free.p[0] - q.x).abs() < 1e-7 && (free.p[1] - q.y).abs() < 1e-7);
        // a bad region is refused, naming the field
        let bad = GnParams {
            region: Some(Region {
                angle_max: 0.1,
                ..sector()
            }),
            ..GnParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().argument(), "angle_max");
    }

    #[test]
    fn an_idr_length_on_its_lower_bound_follows_the_dr_round_trip() {
        let cfg = paper_cfg(8, 8);
        let (mut p, _) = test_state();
        let l0 = 2.0 * cfg.frame.line_of_sight(Vector2::new(p[0], p[1])).distance;
        p[5] = l0;
        // descent pushing L_1 below the bound: its own direction goes, and every remaining
        // direction keeps L_1 − 2‖Q_UE − Q_BS‖ at zero to first order
        let b = vec![0.2, -0.1, 0.3, 0.1, 0.2, -1.0, 0.4];
        let held = lengths_pushed_below(&cfg, &p, &b, None);
        assert_eq!(held, vec![true, false]);
        let (basis, nf) = free_basis(&cfg, None, &p, &b, &held).unwrap();
        assert_eq!(nf, 6);
        let rhat = cfg.frame.line_of_sight(Vector2::new(p[0], p[1])).d_distance;
        for c in basis.chunks(7) {
            assert!(
                (c[5] - 2.0 * (rhat.x * c[0] + rhat.y * c[1])).abs() < 1e-15,
                "{c:?}"
            );
        }
        assert!(basis
            .chunks(7)
            .all(|c| c[5] == 0.0 || c[0] != 0.0 || c[1] != 0.0));
        // pushing inwards, or off the bound: nothing is active (and no region: no basis)
        let b_in = vec![0.2, -0.1, 0.3, 0.1, 0.2, 1.0, 0.4];
        assert_eq!(
            lengths_pushed_below(&cfg, &p, &b_in, None),
            vec![false, false]
        );
        assert!(free_basis(&cfg, None, &p, &b_in, &[false, false]).is_none());
        // a path already held is not reported again
        assert_eq!(
            lengths_pushed_below(&cfg, &p, &b, Some(&held)),
            vec![false, false]
        );
        p[5] = l0 + 0.25;
        assert_eq!(lengths_pushed_below(&cfg, &p, &b, None), vec![false, false]);
    }

    #[test]
    fn a_fit_whose_optimum_is_on_the_length_bound_reaches_it_and_converges() {
        // The noise-free echo has IDR path 1 at 1.5 m below the DR round trip (no valid state
        // explains it): from 0.25 m above the bound, the fit ends with L_1 on the bound, converged,
        // in few attempts (5 measured). Rejecting every step that crosses the bound instead (the
        // fit before the projection and the tangent basis) took 74 attempts to end 3e-11 m above.
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 3);
        let (mut p, h) = test_state();
        let l0 = 2.0 * cfg.frame.line_of_sight(Vector2::new(p[0], p[1])).distance;
        p[5] = l0 - 1.5;
        let y = echo::echo(&cfg, &x, &p, &h).unwrap();
        let mut p0 = p.clone();
        p0[5] = l0 + 0.25;
        let gn = GnParams {
            region: Some(sector()),
            ..GnParams::default()
        };
        let f = fit(&cfg, &x, &y, &p0, &gn).unwrap();
        let l0_fit = 2.0 * (Vector2::new(f.p[0], f.p[1]) - cfg.frame.origin).norm();
        assert!(
            f.reason.converged(),
            "{:?} after {}",
            f.reason,
            f.iterations
        );
        assert!(f.iterations <= 20, "{} attempts", f.iterations);
        // on the bound to rounding: a last tangent step (ΔL = 2 r̂·ΔQ) can land an ulp or so
        // above it, which the projection leaves (the rejecting fit above ended 3e-11 m above,
        // about 4000 ulp)
        let above = f.p[5] - l0_fit;
        assert!(
            (0.0..=8.0 * f64::EPSILON * l0_fit).contains(&above),
            "L_1 − l0 = {above}"
        );
        assert!(valid_state(&cfg, &f.p, f64::INFINITY));
    }

    #[test]
    fn least_squares_matches_normal_equations() {
        let TestFrame { cfg, x, p, h, y } = test_frame(4, 2);
        let f = echo::columns(&cfg, &x, &p).unwrap();
        let ls = least_squares(&f, &y).unwrap();
        for i in 0..3 {
            assert!((ls.h[i] - h[i]).norm() < 1e-12 * h[0].norm());
        }
        assert!(ls.cost < 1e-24 * y.iter().map(|z| z.norm_sqr()).sum::<f64>());
        // duplicate paths: rank-deficient F is detected, not inverted
        let mut pd = p.clone();
        pd[4] = pd[3];
        pd[6] = pd[5];
        let fd = echo::columns(&cfg, &x, &pd).unwrap();
        assert!(least_squares(&fd, &y).is_none());
    }
}

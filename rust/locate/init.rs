//! The automatic initialiser of Algorithm 1 (line 1, `Û_[0]`) when no prior is given, and the
//! successive extraction of the IDR paths that a prior alone does not give.
//!
//! DR: a coarse search over (range, angle, speed) of the matched-filter score
//! |f_0(d, θ, v)ᴴ y|² / ‖f_0‖², evaluated separably: per subcarrier the steering matrices of all
//! angles times the data (faer GEMMs), the symbol sum per speed, then all (angle, speed)
//! columns against the table of range phasors at once. IDR: on the demodulated residual of the
//! current fit, the same score for one more path over (angle, path length), then a joint damped
//! Gauss–Newton refit with the paths found so far.
use crate::c64;
use crate::echo::FrameConfig;
use crate::error::{check_finite, CoreError};
use crate::locate::als_gn::{self, Fit, GnParams, Region};
use crate::locate::structured::Frame;
use crate::steering;
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, Par};
use std::f64::consts::PI;

/// The most points of one initialiser grid (range in `d_step`s, angle in `angle_step`s, IDR
/// path length in metres).
pub const MAX_GRID: usize = 200_000;
/// The most DR starts and speed grid points.
pub const MAX_STARTS: usize = 64;
pub const MAX_SPEEDS: usize = 1000;
/// The most IDR paths a fit may carry (as `Scenario.n_scatterers`).
pub const MAX_PATHS: usize = 32;

/// Search ranges and grids of the initialiser (SI units, angles in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitParams {
    /// UE range search interval (m).
    pub d_min: f64,
    pub d_max: f64,
    /// Range grid step (m).
    pub d_step: f64,
    /// Angle search interval (rad from the array axis) for the UE and the buildings.
    pub angle_min: f64,
    pub angle_max: f64,
    /// Angle grid step (rad).
    pub angle_step: f64,
    /// Speed search interval (m/s) and number of grid points.
    pub v_min: f64,
    pub v_max: f64,
    pub n_v: usize,
    /// Longest IDR path length searched, beyond 2 d̂ (m).
    pub extra_length: f64,
    /// Number of DR candidates tried (multi-start); the fit with the least cost wins.
    pub n_starts: usize,
}

impl Default for InitParams {
    fn default() -> Self {
        InitParams {
            d_min: 2.5,
            d_max: 60.0,
            d_step: 0.5,
            angle_min: 5f64.to_radians(),
            angle_max: 175f64.to_radians(),
            angle_step: 1f64.to_radians(),
            v_min: 0.0,
            v_max: 20.0,
            n_v: 5,
            extra_length: 110.0,
            n_starts: 3,
        }
    }
}

impl InitParams {
    pub fn validate(&self) -> Result<(), CoreError> {
        let checks = [
            ("d_min", self.d_min > 0.0),
            ("d_max", self.d_max > self.d_min),
            ("d_step", self.d_step > 0.0),
            ("angle_min", self.angle_min > 0.0 && self.angle_min < PI),
            (
                "angle_max",
                self.angle_max > self.angle_min && self.angle_max < PI,
            ),
            ("angle_step", self.angle_step > 0.0),
            (
                "v_max",
                self.v_max >= self.v_min && self.v_min.is_finite() && self.v_max.is_finite(),
            ),
            ("n_v", self.n_v >= 1),
            (
                "extra_length",
                self.extra_length > 0.0 && self.extra_length.is_finite(),
            ),
            (
                "n_starts",
                self.n_starts >= 1 && self.n_starts <= MAX_STARTS,
            ),
            ("d_max", self.d_max.is_finite()),
            ("n_v", self.n_v <= MAX_SPEEDS),
        ];
        for (name, ok) in checks {
            if !ok {
                return Err(CoreError::invalid(
                    name,
                    format!("invalid initialiser setting in {self:?}"),
                ));
            }
        }
        // Grid sizes before anything is allocated: a range or angle grid beyond MAX_GRID points
        // would take hours (or, unchecked, overflow its index), e.g. d_max = 1e12.
        let points = [
            ("d_step", (self.d_max - self.d_min) / self.d_step),
            (
                "angle_step",
                (self.angle_max - self.angle_min) / self.angle_step,
            ),
            ("extra_length", self.extra_length),
        ];
        for (name, n) in points {
            if n.is_nan() || n > MAX_GRID as f64 {
                return Err(CoreError::invalid(
                    name,
                    format!("the initialiser grid would have {n:.3e} points, at most {MAX_GRID}"),
                ));
            }
        }
        Ok(())
    }

    fn grid(lo: f64, hi: f64, step: f64) -> Vec<f64> {
        let n = ((hi - lo) / step + 1e-9).floor() as usize + 1;
        (0..n).map(|i| lo + i as f64 * step).collect()
    }

    fn speeds(&self) -> Vec<f64> {
        if self.n_v == 1 {
            return vec![0.5 * (self.v_min + self.v_max)];
        }
        (0..self.n_v)
            .map(|i| self.v_min + (self.v_max - self.v_min) * i as f64 / (self.n_v - 1) as f64)
            .collect()
    }
}

/// The angle grid of the searches and, per subcarrier n, its conjugate steering matrices
/// C_n[a, t] = e^{+jκ_n t cos θ_a} (transmit) and R_n[a, r] (receive), built once per frame.
pub struct Search<'a> {
    pub cfg: &'a FrameConfig,
    pub ip: &'a InitParams,
    angles: Vec<f64>,
    tx: Vec<Mat<c64>>,
    rx: Vec<Mat<c64>>,
    /// UE ranges of the DR search and their round-trip lengths' phasors
    dists: Vec<f64>,
    dr_table: LengthTable,
    /// excess lengths 0, 2·d_step, … ≤ extra_length of the IDR search (shifted per fit)
    idr_table: LengthTable,
}

impl<'a> Search<'a> {
    pub fn new(cfg: &'a FrameConfig, ip: &'a InitParams) -> Self {
        let angles = InitParams::grid(ip.angle_min, ip.angle_max, ip.angle_step);
        let steer = |elements: usize| -> Vec<Mat<c64>> {
            (0..cfg.n_sub)
                .map(|n| {
                    let kap = cfg.kappa(n);
                    let mut m = Mat::<c64>::zeros(angles.len(), elements);
                    for (a, th) in angles.iter().enumerate() {
                        let step = steering::conj_element(kap, 1, th.cos());
                        let row = steering::powers(c64::new(1.0, 0.0), step);
                        for (e, v) in row.take(elements).enumerate() {
                            m[(a, e)] = v;
                        }
                    }
                    m
                })
                .collect()
        };
        let dists = InitParams::grid(ip.d_min, ip.d_max, ip.d_step);
        let dr_table = LengthTable::new(cfg, dists.iter().map(|d| 2.0 * d).collect());
        let idr_table =
            LengthTable::new(cfg, InitParams::grid(0.0, ip.extra_length, 2.0 * ip.d_step));
        Search {
            cfg,
            ip,
            tx: steer(cfg.n_tx),
            rx: steer(cfg.n_rx),
            angles,
            dists,
            dr_table,
            idr_table,
        }
    }
}

/// The phasors P[l, n] = e^{+j2π f_n L_l/c} of a grid of path lengths, split into real and
/// imaginary parts (faer matrices, lengths × subcarriers).
struct LengthTable {
    lengths: Vec<f64>,
    re: Mat<f64>,
    im: Mat<f64>,
}

/// Columns scored per GEMM block in [`LengthTable::best`].
const SCORE_BLOCK: usize = 256;

impl LengthTable {
    fn new(cfg: &FrameConfig, lengths: Vec<f64>) -> Self {
        let ph = |l: usize, n: usize| 2.0 * PI * cfg.freq(n) * lengths[l] / cfg.c;
        let re = Mat::from_fn(lengths.len(), cfg.n_sub, |l, n| ph(l, n).cos());
        let im = Mat::from_fn(lengths.len(), cfg.n_sub, |l, n| ph(l, n).sin());
        LengthTable { lengths, re, im }
    }

    /// For every column g = gr + j gi (N_c × columns): the max over the grid of
    /// |Σ_n e^{+j2π f_n L/c} g[n]|² and the first length attaining it. The scores of all
    /// lengths are four real faer GEMMs, S = P · g, over blocks of `SCORE_BLOCK` columns (the
    /// memory stays bounded whatever the grids).
    fn best(&self, gr: &Mat<f64>, gi: &Mat<f64>) -> Vec<(f64, f64)> {
        let (nl, nc) = (self.lengths.len(), gr.ncols());
        let mut out = Vec::with_capacity(nc);
        let mut sr = Mat::<f64>::zeros(nl, SCORE_BLOCK.min(nc));
        let mut si = Mat::<f64>::zeros(nl, SCORE_BLOCK.min(nc));
        for c0 in (0..nc).step_by(SCORE_BLOCK) {
            let w = SCORE_BLOCK.min(nc - c0);
            let (gr, gi) = (gr.subcols(c0, w), gi.subcols(c0, w));
            let (mut sr, mut si) = (sr.subcols_mut(0, w), si.subcols_mut(0, w));
            matmul(sr.rb_mut(), Accum::Replace, &self.re, gr, 1.0, Par::Seq);
            matmul(sr.rb_mut(), Accum::Add, &self.im, gi, -1.0, Par::Seq);
            matmul(si.rb_mut(), Accum::Replace, &self.re, gi, 1.0, Par::Seq);
            matmul(si.rb_mut(), Accum::Add, &self.im, gr, 1.0, Par::Seq);
            let (sr, si) = (sr.rb(), si.rb());
            out.extend((0..w).map(|c| {
                let a = sr.col(c).try_as_col_major().unwrap().as_slice();
                let b = si.col(c).try_as_col_major().unwrap().as_slice();
                let mut best = (f64::NEG_INFINITY, 0);
                for (l, (x, y)) in a.iter().zip(b).enumerate() {
                    let v = x * x + y * y;
                    if v > best.0 {
                        best = (v, l);
                    }
                }
                (best.0, self.lengths[best.1])
            }));
        }
        out
    }
}

/// Are two grid angles at least `PEAK_SEPARATION` grid steps apart? (Counted in steps, so that
/// round-off in the grid does not decide.)
fn apart(a: f64, b: f64, step: f64) -> bool {
    ((a - b).abs() / step).round() >= PEAK_SEPARATION
}

/// Peaks kept by the searches are at least this many angle grid steps apart (3° at the default).
const PEAK_SEPARATION: f64 = 3.0;

/// A DR candidate of the coarse search: (score, range, angle, speed).
#[derive(Debug, Clone, Copy)]
pub struct DrCandidate {
    pub score: f64,
    pub distance: f64,
    pub angle: f64,
    pub speed: f64,
}

/// The coarse DR search: the best candidates at separated local maxima in angle.
pub fn coarse_dr(cfg: &FrameConfig, x: &[c64], y: &[c64], ip: &InitParams) -> Vec<DrCandidate> {
    coarse_dr_with(&Search::new(cfg, ip), x, y, ip.n_starts).0
}

/// Reserve DR starts of the coarse search, tried when the winner touches the feasible region's
/// boundary (docs/model.md §4 step 4).
pub const N_RESERVE_STARTS: usize = 5;

/// The coarse search's candidates and the most energy N_R Σ_n Σ_m |a_n^H(θ) x_{n,m}|² a column
/// of F has over the angle grid (the peak of the transmit beam).
fn coarse_dr_with(sr: &Search, x: &[c64], y: &[c64], n_out: usize) -> (Vec<DrCandidate>, f64) {
    let (cfg, ip, angles) = (sr.cfg, sr.ip, &sr.angles);
    let (nsub, nsym, na) = (cfg.n_sub, cfg.n_sym, sr.angles.len());
    let (dists, table) = (&sr.dists, &sr.dr_table);
    let speeds = ip.speeds();
    let nv = speeds.len();
    // dop[m, v] = e^{−j2π f_d(v) m T_sym}
    let dop = Mat::<c64>::from_fn(nsym, nv, |m, v| {
        c64::cis(-2.0 * PI * cfg.doppler(speeds[v]) * m as f64 * cfg.symbol_time_s)
    });
    // g[n, (angle, speed)] = Σ_m dop[m, v] conj(u[a, m]) w[a, m] with u = C_n X_n, w = R_n Y_n
    let mut gr = Mat::<f64>::zeros(nsub, na * nv);
    let mut gi = Mat::<f64>::zeros(nsub, na * nv);
    let mut norms = vec![0.0; na];
    for n in 0..nsub {
        let xn = Mat::<c64>::from_fn(cfg.n_tx, nsym, |t, m| x[(n * nsym + m) * cfg.n_tx + t]);
        let yn = Mat::<c64>::from_fn(cfg.n_rx, nsym, |r, m| y[(n * nsym + m) * cfg.n_rx + r]);
        let u = &sr.tx[n] * &xn;
        let w = &sr.rx[n] * &yn;
        let q = Mat::<c64>::from_fn(na, nsym, |a, m| u[(a, m)].conj() * w[(a, m)]);
        let gn = &q * &dop;
        for a in 0..na {
            norms[a] += (0..nsym).map(|m| u[(a, m)].norm_sqr()).sum::<f64>();
            for v in 0..nv {
                gr[(n, a * nv + v)] = gn[(a, v)].re;
                gi[(n, a * nv + v)] = gn[(a, v)].im;
            }
        }
    }
    // every (angle, speed) scored over every range at once
    let scored = table.best(&gr, &gi);
    let mut per_angle = Vec::with_capacity(na);
    for (a, &th) in angles.iter().enumerate() {
        let norm = norms[a] * cfg.n_rx as f64;
        let mut best = DrCandidate {
            score: 0.0,
            distance: dists[0],
            angle: th,
            speed: speeds[0],
        };
        if norm > 0.0 {
            for (iv, &v) in speeds.iter().enumerate() {
                let (sc, l) = scored[a * nv + iv];
                if sc / norm > best.score {
                    best = DrCandidate {
                        score: sc / norm,
                        distance: 0.5 * l,
                        angle: th,
                        speed: v,
                    };
                }
            }
        }
        per_angle.push(best);
    }
    // local maxima in angle, best first, at least PEAK_SEPARATION grid steps apart
    let mut peaks: Vec<DrCandidate> = (0..per_angle.len())
        .filter(|&i| {
            (i == 0 || per_angle[i].score >= per_angle[i - 1].score)
                && (i + 1 == per_angle.len() || per_angle[i].score >= per_angle[i + 1].score)
        })
        .map(|i| per_angle[i])
        .collect();
    peaks.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out: Vec<DrCandidate> = Vec::new();
    for c in peaks {
        if out.iter().all(|o| apart(o.angle, c.angle, ip.angle_step)) {
            out.push(c);
        }
        if out.len() == n_out {
            break;
        }
    }
    let peak = cfg.n_rx as f64 * norms.iter().fold(0.0, |a: f64, &b| a.max(b));
    (out, peak)
}

/// Candidates for one more IDR path given the demodulated residual `zr` (N_c, N_R) of the
/// current fit at `p` (see [`crate::locate::structured::Point::demodulated_residual`]): up to
/// `n` (score, angle, path length) triples at separated local maxima of the score, best first;
/// the score is |fᴴ r|² of the new column f (divide by ‖f‖² for the energy it would explain).
pub fn next_paths(sr: &Search, zr: &[c64], p: &[f64], n: usize) -> Vec<(f64, f64, f64)> {
    let (cfg, ip) = (sr.cfg, sr.ip);
    let (nsub, nr, na) = (cfg.n_sub, cfg.n_rx, sr.angles.len());
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let l0 = 2.0 * los.distance;
    // the score of angle θ at length L = l0 + e is
    // |Σ_n e^{+j2π f_n e/c} · e^{+j2π f_n l0/c} Σ_r conj(b_n(θ)[r]) zr[n,r]|²
    let mut gr = Mat::<f64>::zeros(nsub, na);
    let mut gi = Mat::<f64>::zeros(nsub, na);
    for n in 0..nsub {
        let shift = c64::cis(2.0 * PI * cfg.freq(n) * l0 / cfg.c);
        let zn = Mat::<c64>::from_fn(nr, 1, |r, _| zr[n * nr + r] * shift);
        let g = &sr.rx[n] * &zn;
        for a in 0..na {
            gr[(n, a)] = g[(a, 0)].re;
            gi[(n, a)] = g[(a, 0)].im;
        }
    }
    let scores: Vec<(f64, f64, f64)> = sr
        .idr_table
        .best(&gr, &gi)
        .into_iter()
        .zip(&sr.angles)
        .map(|((sc, e), &th)| (sc, th, (l0 + e).max(l0 + 1e-3)))
        .collect();
    let mut peaks: Vec<(f64, f64, f64)> = (0..scores.len())
        .filter(|&i| {
            (i == 0 || scores[i].0 >= scores[i - 1].0)
                && (i + 1 == scores.len() || scores[i].0 >= scores[i + 1].0)
        })
        .map(|i| scores[i])
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    for (sc, th, l) in peaks {
        if out.iter().all(|o| apart(o.1, th, ip.angle_step)) {
            out.push((sc, th, l));
        }
        if out.len() == n {
            break;
        }
    }
    out
}

/// Inserts path (θ, L) into a state vector with K paths, giving K + 1.
fn push_path(p: &[f64], theta: f64, length: f64) -> Vec<f64> {
    let k = (p.len() - 3) / 2;
    let mut q = Vec::with_capacity(p.len() + 2);
    q.extend_from_slice(&p[..3 + k]);
    q.push(theta);
    q.extend_from_slice(&p[3 + k..]);
    q.push(length);
    q
}

/// The looser settings of the search fits (a start's stages and exchanges).
pub fn search_params(gn: &GnParams) -> GnParams {
    GnParams {
        tol: gn.tol.max(1e-7),
        max_iter: gn.max_iter.min(40),
        ..gn.clone()
    }
}

/// Fits the DR from `p_dr` = (x, y, v), then adds the K IDR paths one at a time, refitting all.
pub fn extract_paths(fr: &Frame, sr: &Search, p_dr: [f64; 3], k: usize, gn: &GnParams) -> Fit {
    let (cfg, ip) = (fr.cfg, sr.ip);
    // the search fits stop early; the caller refines the winner at the full tolerance
    let gn = &search_params(gn);
    let mut fit = als_gn::fit_frame(fr, &p_dr, gn);
    for _ in 0..k {
        let zr = match als_gn::evaluate(fr, &fit.p, gn.max_excess_length) {
            Some(pt) => pt.demodulated_residual(),
            None => fr.demodulated(&fit.p),
        };
        // try the best few candidates for the new path; keep the least cost
        let mut best: Option<Fit> = None;
        for (_, th, l) in next_paths(sr, &zr, &fit.p, ip.n_starts) {
            let f = als_gn::fit_frame(fr, &push_path(&fit.p, th, l), gn);
            if best.as_ref().is_none_or(|b| f.cost < b.cost) {
                best = Some(f);
            }
        }
        match best {
            Some(b) => fit = b,
            None => break,
        }
    }
    if (fit.p.len() - 3) / 2 != k {
        // no candidate at all (all-zero residual): pad with copies spread over the cell
        while (fit.p.len() - 3) / 2 < k {
            let j = (fit.p.len() - 3) / 2;
            let l0 = als_gn::dr_round_trip(cfg, &fit.p);
            fit.p = push_path(
                &fit.p,
                ip.angle_min + (j as f64 + 0.5) * (ip.angle_max - ip.angle_min) / k as f64,
                l0 + 1.0 + j as f64,
            );
        }
        fit.h.resize(k + 1, c64::new(0.0, 0.0));
        fit.reason = als_gn::StopReason::Degenerate;
        return fit;
    }
    // An IDR path can settle on the true DR while the DR explains an IDR path (a local
    // minimum): try each exchange of the DR with an IDR path and keep the least cost.
    for j in 1..=k {
        if let Some(ps) = swap_dr(cfg, &fit.p, j, gn.max_excess_length) {
            let alt = als_gn::fit_frame(fr, &ps, gn);
            if alt.cost < fit.cost {
                fit = alt;
            }
        }
    }
    fit
}

/// Algorithm 1 from a predicted state, with the exchange moves of the full search (the
/// tracker's warm fit, docs/model.md §10.3): one fit from `p0` at `gn`, then the DR ↔ IDR
/// exchange ([`swap_dr`]) with every IDR path close to the DR ([`close_to_dr`]: a building
/// next to the UE gives an IDR path nearly equal to the DR, and a fit can settle with the two
/// exchanged), each fitted at the search settings ([`search_params`]). The exchange of least
/// cost, when it costs less than the fit, is refined at `gn` and kept if that converged and
/// still costs less. `p0` and `gn` must be checked (as [`als_gn::fit_frame`]).
pub fn fit_with_exchanges(fr: &Frame, p0: &[f64], gn: &GnParams) -> Fit {
    let fit = als_gn::fit_frame(fr, p0, gn);
    let k = (fit.p.len() - 3) / 2;
    let sgn = search_params(gn);
    let mut best: Option<Fit> = None;
    for j in 0..k {
        if !close_to_dr(fr.cfg, &fit.p, j) {
            continue;
        }
        if let Some(ps) = swap_dr(fr.cfg, &fit.p, j + 1, gn.max_excess_length) {
            let alt = als_gn::fit_frame(fr, &ps, &sgn);
            if alt.cost < fit.cost && best.as_ref().is_none_or(|b| alt.cost < b.cost) {
                best = Some(alt);
            }
        }
    }
    if let Some(b) = best {
        let alt = als_gn::fit_frame(fr, &b.p, gn);
        if alt.reason.converged() && alt.cost < fit.cost {
            return alt;
        }
    }
    fit
}

/// [`fit_with_exchanges`] on unchecked inputs (the checks of [`als_gn::fit`]).
pub fn fit_exchanging(
    cfg: &FrameConfig,
    x: &[c64],
    y: &[c64],
    p0: &[f64],
    gn: &GnParams,
) -> Result<Fit, CoreError> {
    let fr = als_gn::checked_frame(cfg, x, y, p0, gn)?;
    Ok(fit_with_exchanges(&fr, p0, gn))
}

/// Whether IDR path `j` (0-based) of `p` lies within one resolution cell of the DR: a path
/// length within [`CLOSE_LENGTH`] of the resolution c/(N_c Δf) of the DR round trip and a
/// direction cosine within one beamwidth 2/N_R of the DR's (the pair rule of the polish,
/// docs/model.md §4 step 4).
pub fn close_to_dr(cfg: &FrameConfig, p: &[f64], j: usize) -> bool {
    let k = (p.len() - 3) / 2;
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let (cos_j, len_j) = (p[3 + j].cos(), p[3 + k + j]);
    let resolution = cfg.c / (cfg.n_sub as f64 * cfg.subcarrier_spacing_hz);
    (len_j - 2.0 * los.distance).abs() <= CLOSE_LENGTH * resolution
        && (cos_j - los.cos).abs() <= 2.0 / cfg.n_rx as f64
}

/// The state with the DR and IDR path `j` exchanged (None when the result is not physical).
fn swap_dr(cfg: &FrameConfig, p: &[f64], j: usize, max_excess: f64) -> Option<Vec<f64>> {
    let k = (p.len() - 3) / 2;
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let (th, l) = (p[2 + j], p[2 + k + j]);
    let q = cfg.frame.point(0.5 * l, th);
    let mut out = p.to_vec();
    out[0] = q.x;
    out[1] = q.y;
    out[2 + j] = los.cos.clamp(-1.0, 1.0).acos();
    // the old DR becomes an IDR path; keep every IDR strictly longer than the new DR (a small
    // slack off the constraint boundary, so the refit is free to move both ways)
    let slack = 0.25;
    for i in 1..=k {
        let li = if i == j {
            2.0 * los.distance
        } else {
            p[2 + k + i]
        };
        out[2 + k + i] = li.max(l + slack);
    }
    als_gn::valid_state(cfg, &out, max_excess).then_some(out)
}

/// Inserts path (θ, L) into a K-path state at IDR slot `j` (0-based), giving K + 1 paths.
fn insert_path(p: &[f64], j: usize, theta: f64, length: f64) -> Vec<f64> {
    let k = (p.len() - 3) / 2;
    let mut q = Vec::with_capacity(p.len() + 2);
    q.extend_from_slice(&p[..3 + j]);
    q.push(theta);
    q.extend_from_slice(&p[3 + j..3 + k + j]);
    q.push(length);
    q.extend_from_slice(&p[3 + k + j..]);
    q
}

/// The state without IDR path `j` (0-based).
fn remove_path(p: &[f64], j: usize) -> Vec<f64> {
    let k = (p.len() - 3) / 2;
    p.iter()
        .enumerate()
        .filter(|&(i, _)| i != 3 + j && i != 3 + k + j)
        .map(|(_, &v)| v)
        .collect()
}

/// Starts that re-split a DR and an IDR path `j` (0-based) lying within one resolution cell of
/// each other: the pair's direction cosines set to c̄ ± s/2 around their mean c̄, for the
/// separations s in [`SPLITS`] × the beamwidth 2/N_R, both orders; the UE range and speed and
/// the other paths kept, every IDR length at least 0.25 m above the DR round trip. None when the
/// pair is not that close.
fn split_starts(cfg: &FrameConfig, p: &[f64], j: usize) -> Vec<Vec<f64>> {
    let k = (p.len() - 3) / 2;
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let l0 = 2.0 * los.distance;
    if !close_to_dr(cfg, p, j) {
        return Vec::new();
    }
    let cos_j = p[3 + j].cos();
    let beam = 2.0 / cfg.n_rx as f64;
    let mid = 0.5 * (cos_j + los.cos);
    let mut out = Vec::new();
    for &f in SPLITS.iter() {
        for sign in [1.0, -1.0] {
            let s = sign * f * beam;
            let (c0, cj) = (mid + 0.5 * s, mid - 0.5 * s);
            if c0.abs() >= 1.0 || cj.abs() >= 1.0 {
                continue;
            }
            let q = cfg.frame.point(los.distance, c0.acos());
            let mut st = p.to_vec();
            st[0] = q.x;
            st[1] = q.y;
            st[3 + j] = cj.acos();
            for l in &mut st[3 + k..] {
                *l = l.max(l0 + 0.25);
            }
            out.push(st);
        }
    }
    out
}

/// Separations of [`split_starts`], in beamwidths 2/N_R of the direction cosine.
const SPLITS: [f64; 3] = [0.1, 0.3, 0.7];
/// A DR and an IDR path closer than this fraction of the path-length resolution c/(N_c Δf)
/// (and one beamwidth in cos θ) are re-split by [`split_starts`].
const CLOSE_LENGTH: f64 = 0.25;

/// The same DR at the other end of the angle sector (the ULA's spatial aliasing at d_A = λ/2
/// makes the two ends of [0, π] nearly the same direction: a fit that runs into one end may
/// belong at the other); the IDR lengths kept at least 0.25 m above the DR round trip.
fn dr_alias(cfg: &FrameConfig, p: &[f64], region: &Region) -> Vec<f64> {
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let angle = los.cos.clamp(-1.0, 1.0).acos();
    let mid = 0.5 * (region.angle_min + region.angle_max);
    let other = if angle < mid {
        region.angle_max
    } else {
        region.angle_min
    };
    let q = cfg.frame.point(los.distance, other);
    let mut st = p.to_vec();
    st[0] = q.x;
    st[1] = q.y;
    let k = (p.len() - 3) / 2;
    for l in &mut st[3 + k..] {
        *l = l.max(2.0 * los.distance + 0.25);
    }
    st
}

/// Signs that a search result is stuck (docs/model.md §4 step 4, "Doubts").
struct Doubts {
    touches: als_gn::Touches,
    /// The residual holds one more path: its best single-column score explains more than
    /// [`UNEXPLAINED`] × σ̂², σ̂² = cost / (N_c M N_R) (noise alone gives a few σ̂²).
    unexplained: bool,
    /// An IDR gain above the DR's, which the triangle inequality rules out (docs/model.md §2).
    dr_weaker: bool,
}

impl Doubts {
    fn of(fr: &Frame, sr: &Search, fit: &Fit, gn: &GnParams, region: &Region) -> Self {
        let touches = region.touches(fr.cfg, &fit.p, gn.max_excess_length);
        let k = (fit.p.len() - 3) / 2;
        let h0 = fit.h.first().map_or(0.0, |h| h.norm());
        let dr_weaker = fit.h.iter().skip(1).any(|h| h.norm() > h0);
        let unexplained = k > 0
            && match als_gn::evaluate(fr, &fit.p, gn.max_excess_length) {
                Some(pt) => {
                    let zr = pt.demodulated_residual();
                    let sigma2 = pt.cost / fr.cfg.rows() as f64;
                    let best = next_paths(sr, &zr, &fit.p, 1).first().map_or(0.0, |c| c.0);
                    best > UNEXPLAINED * sigma2 * pt.column_energy()
                }
                None => false,
            };
        Doubts {
            touches,
            unexplained,
            dr_weaker,
        }
    }

    /// Is the UE itself in doubt (then the reserve coarse starts are tried)?
    fn dr(&self) -> bool {
        self.touches.dr() || self.unexplained || self.dr_weaker
    }

    /// Are the paths in doubt as a whole (then the cluster starts are tried)? A bound touched,
    /// an IDR gain off the path-loss law by more than [`LAW_FACTOR`] ([`off_law`]), or the UE
    /// where the transmit beam puts less than [`BEAM_OFF`] of its peak energy (`peak_energy`,
    /// the most ‖f_k‖² over the angle grid): the fit then explains the echo through a
    /// sidelobe, with gains inflated to match.
    fn cluster(&self, fr: &Frame, fit: &Fit, peak_energy: f64) -> bool {
        self.touches.any()
            || off_law(fr, fit, LAW_FACTOR)
            || column_energy(fr, fit) < BEAM_OFF * peak_energy
    }
}

/// Threshold of [`off_law`] in [`Doubts::cluster`].
const LAW_FACTOR: f64 = 3.0;
/// Fraction of the transmit beam's peak energy below which the UE is in doubt.
const BEAM_OFF: f64 = 0.25;
/// [`cancel_ratio`] below which the winner holds a cancelling pair.
const CANCELLING: f64 = 0.3;
/// The cancelling pair's separation is scaled by this in the merge move ([`merge_pair`]).
const MERGE_FACTOR: f64 = 0.1;

/// Threshold of [`Doubts::unexplained`], in units of σ̂².
const UNEXPLAINED: f64 = 30.0;

/// IDR path `j` (0-based) at the other end of the angle sector when its angle is at an end
/// (the aliasing of [`dr_alias`]); else None.
fn idr_alias(p: &[f64], j: usize, region: &Region) -> Option<Vec<f64>> {
    let t = p[3 + j];
    let at = |b: f64| (t - b).abs() <= 1e-9 * (1.0 + b);
    let other = if at(region.angle_min) {
        region.angle_max
    } else if at(region.angle_max) {
        region.angle_min
    } else {
        return None;
    };
    let mut st = p.to_vec();
    st[3 + j] = other;
    Some(st)
}

/// Moves on a search result that may be stuck (docs/model.md §4 step 4, "Polish"), repeated while
/// one of them lowers the cost (at most [`POLISH_ROUNDS`] rounds): an IDR path on a bound of
/// the feasible region — every IDR path when the residual holds one more path or an IDR gain
/// exceeds the DR's — is re-extracted (removed, the residual of the others scanned for one
/// more path, the best candidates refitted); a DR at an end of the angle sector is tried at the
/// other end, and so is an IDR path ([`idr_alias`]); when an IDR gain exceeds the DR's, the DR
/// is exchanged with each IDR path ([`swap_dr`]); a DR and an IDR path within one resolution
/// cell are re-split ([`split_starts`]).
fn polish(fr: &Frame, sr: &Search, mut fit: Fit, gn: &GnParams, region: &Region) -> Fit {
    let cfg = fr.cfg;
    let k = (fit.p.len() - 3) / 2;
    let sgn = search_params(gn);
    for _ in 0..POLISH_ROUNDS {
        let doubts = Doubts::of(fr, sr, &fit, gn, region);
        let all = doubts.unexplained || doubts.dr_weaker;
        let mut starts: Vec<Vec<f64>> = Vec::new();
        for j in 0..k {
            if all || doubts.touches.idr[j] {
                let rest = remove_path(&fit.p, j);
                let zr = match als_gn::evaluate(fr, &rest, gn.max_excess_length) {
                    Some(pt) => pt.demodulated_residual(),
                    None => continue,
                };
                for (_, th, l) in next_paths(sr, &zr, &rest, sr.ip.n_starts) {
                    starts.push(insert_path(&rest, j, th, l));
                }
            }
        }
        if doubts.touches.dr_angle {
            starts.push(dr_alias(cfg, &fit.p, region));
        }
        for j in 0..k {
            if let Some(st) = idr_alias(&fit.p, j, region) {
                starts.push(st);
            }
            if doubts.dr_weaker {
                starts.extend(swap_dr(cfg, &fit.p, j + 1, gn.max_excess_length));
            }
        }
        for j in 0..k {
            starts.extend(split_starts(cfg, &fit.p, j));
        }
        let mut improved = false;
        for st in starts {
            let f = als_gn::fit_frame(fr, &st, &sgn);
            if f.reason != als_gn::StopReason::Degenerate && f.cost < fit.cost {
                fit = f;
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    fit
}

/// ‖f_k‖² of the columns of F at the fit's state (all columns have the same norm).
fn column_energy(fr: &Frame, fit: &Fit) -> f64 {
    fr.point(&fit.p).map_or(0.0, |pt| pt.column_energy())
}

/// ‖F ĥ‖² / Σ_k |ĥ_k|² ‖f_k‖²: about 1 for separated paths, ≪ 1 when nearly collinear columns
/// cancel with large opposite gains.
fn cancel_ratio(fr: &Frame, fit: &Fit) -> f64 {
    let e = column_energy(fr, fit);
    let s: f64 = fit.h.iter().map(|h| h.norm_sqr()).sum();
    if e * s > 0.0 {
        (fr.ynorm - fit.cost).max(0.0) / (e * s)
    } else {
        1.0
    }
}

/// Is an IDR gain off the path-loss law |α_k| / |α_0| = (L_0 / L_k)² (docs/model.md §2) by more
/// than a factor `fac` either way?
fn off_law(fr: &Frame, fit: &Fit, fac: f64) -> bool {
    let k = (fit.p.len() - 3) / 2;
    let l0 = 2.0
        * fr.cfg
            .frame
            .line_of_sight(nalgebra::Vector2::new(fit.p[0], fit.p[1]))
            .distance;
    let g0 = fit.h[0].norm() * l0 * l0;
    (0..k).any(|j| {
        let l = fit.p[3 + k + j];
        let r = fit.h[j + 1].norm() * l * l / g0;
        !(r <= fac && r >= 1.0 / fac)
    })
}

/// The state with the two paths of largest gain (DR included) moved towards their mean
/// direction cosine and length, their separation scaled by `factor`; every IDR length kept at
/// least the new DR round trip. None for K = 0.
fn merge_pair(cfg: &FrameConfig, p: &[f64], h: &[c64], factor: f64) -> Option<Vec<f64>> {
    let k = (p.len() - 3) / 2;
    if k == 0 || h.len() != k + 1 {
        return None;
    }
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let mut cs: Vec<f64> = std::iter::once(los.cos)
        .chain(p[3..3 + k].iter().map(|t| t.cos()))
        .collect();
    let mut ls: Vec<f64> = std::iter::once(2.0 * los.distance)
        .chain(p[3 + k..].iter().copied())
        .collect();
    let mut order: Vec<usize> = (0..=k).collect();
    order.sort_by(|&a, &b| h[b].norm().total_cmp(&h[a].norm()));
    let (a, b) = (order[0], order[1]);
    let (cm, lm) = (0.5 * (cs[a] + cs[b]), 0.5 * (ls[a] + ls[b]));
    for i in [a, b] {
        cs[i] = cm + factor * (cs[i] - cm);
        ls[i] = lm + factor * (ls[i] - lm);
    }
    let q = cfg.frame.point(0.5 * ls[0], cs[0].clamp(-1.0, 1.0).acos());
    let mut st = p.to_vec();
    st[0] = q.x;
    st[1] = q.y;
    for j in 0..k {
        st[3 + j] = cs[j + 1].clamp(-1.0, 1.0).acos();
        st[3 + k + j] = ls[j + 1].max(ls[0]);
    }
    Some(st)
}

/// Cluster patterns: direction-cosine offsets of the two re-placed IDR paths from the DR's, in
/// units of 1/N_R (half a beamwidth), and their excess lengths in resolutions c/(N_c Δf).
const CLUSTER_ANGLES: [(f64, f64); 6] = [
    (-1.0, 1.0),
    (1.0, 2.0),
    (-1.0, -2.0),
    (-0.5, 0.5),
    (0.5, 1.0),
    (-0.5, -1.0),
];
const CLUSTER_LENGTHS: [(f64, f64); 5] = [
    (0.05, 0.15),
    (0.15, 0.05),
    (0.03, 0.3),
    (0.3, 0.03),
    (0.13, 0.14),
];

/// Number of cluster starts: the first 12 of the 30 (angle, length) pairs, pattern t taking
/// `CLUSTER_ANGLES[t % 6]` and `CLUSTER_LENGTHS[t % 5]` (every angle pair twice, every length
/// pair at least twice).
const N_CLUSTER: usize = 12;

/// Cluster starts (docs/model.md §4 step 4, "Cluster starts"): the two IDR paths of largest gain (the
/// one path for K = 1) re-placed around the DR of `p`, inside its resolution cell, in the
/// [`N_CLUSTER`] patterns; the DR, the speed and any other paths kept, every IDR length at
/// least 0.25 m above the DR round trip.
fn cluster_starts(cfg: &FrameConfig, p: &[f64], h: &[c64]) -> Vec<Vec<f64>> {
    let n = N_CLUSTER;
    let k = (p.len() - 3) / 2;
    if k == 0 {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| {
        let g = |i: usize| h.get(i + 1).map_or(0.0, |z| z.norm());
        g(b).total_cmp(&g(a))
    });
    let los = cfg.frame.line_of_sight(nalgebra::Vector2::new(p[0], p[1]));
    let l0 = 2.0 * los.distance;
    let half = 1.0 / cfg.n_rx as f64;
    let res = cfg.c / (cfg.n_sub as f64 * cfg.subcarrier_spacing_hz);
    (0..n)
        .map(|t| {
            let (a, b) = CLUSTER_ANGLES[t % CLUSTER_ANGLES.len()];
            let (la, lb) = CLUSTER_LENGTHS[t % CLUSTER_LENGTHS.len()];
            let mut st = p.to_vec();
            for l in &mut st[3 + k..] {
                *l = l.max(l0 + 0.25);
            }
            for (slot, (da, dl)) in order.iter().take(2).zip([(a, la), (b, lb)]) {
                st[3 + slot] = (los.cos + da * half).clamp(-1.0, 1.0).acos();
                st[3 + k + slot] = l0 + dl * res;
            }
            st
        })
        .collect()
}

/// Most rounds of [`polish`].
const POLISH_ROUNDS: usize = 3;

/// Algorithm 1: multi-start from the prior (when given) and the coarse DR candidates; the
/// least cost wins. With a feasible region (`gn.region`): the winner is polished ([`polish`]);
/// a winner still in doubt ([`Doubts::dr`]: its UE on the region's boundary, a path left in the
/// residual, or an IDR gain above the DR's) is not trusted until the reserve coarse starts
/// ([`N_RESERVE_STARTS`]) have been tried as well.
pub fn locate_proposed(
    cfg: &FrameConfig,
    x: &[c64],
    y: &[c64],
    k: usize,
    prior: Option<[f64; 3]>,
    ip: &InitParams,
    gn: &GnParams,
) -> Result<Fit, CoreError> {
    ip.validate()?;
    gn.validate()?;
    cfg.check_frame(x, y)?;
    if let Some(pr) = prior {
        check_finite("prior", &pr)?;
    }
    let fr = Frame::new(cfg, x, y);
    let sr = Search::new(cfg, ip);
    let n_reserve = if gn.region.is_some() {
        N_RESERVE_STARTS
    } else {
        0
    };
    let (mut cands, peak_energy) = coarse_dr_with(&sr, x, y, ip.n_starts + n_reserve);
    let reserve = cands.split_off(ip.n_starts.min(cands.len()));
    let from = |c: &DrCandidate| {
        let q = cfg.frame.point(c.distance, c.angle);
        extract_paths(&fr, &sr, [q.x, q.y, c.speed], k, gn)
    };
    let mut best: Option<Fit> = prior.map(|pr| extract_paths(&fr, &sr, pr, k, gn));
    for c in &cands {
        let f = from(c);
        if best.as_ref().is_none_or(|b| f.cost < b.cost) {
            best = Some(f);
        }
    }
    if let Some(region) = gn.region {
        if let Some(b) = best.take() {
            let mut b = polish(&fr, &sr, b, gn, &region);
            if Doubts::of(&fr, &sr, &b, gn, &region).dr() {
                for c in &reserve {
                    let f = from(c);
                    if f.cost < b.cost {
                        b = polish(&fr, &sr, f, gn, &region);
                    }
                }
            }
            // a winner whose paths break the path-loss law, whose UE sits outside the
            // transmit beam's main lobe or that touches a bound: the cluster starts
            if k > 0 && Doubts::of(&fr, &sr, &b, gn, &region).cluster(&fr, &b, peak_energy) {
                let sgn = search_params(gn);
                for st in cluster_starts(cfg, &b.p, &b.h) {
                    let f = als_gn::fit_frame(&fr, &st, &sgn);
                    if f.reason != als_gn::StopReason::Degenerate && f.cost < b.cost {
                        b = f;
                    }
                }
            }
            best = Some(b);
        }
    }
    Ok(match best {
        Some(b) => {
            // refine the winner at the caller's tolerance
            let fine = als_gn::fit_frame(&fr, &b.p, gn);
            let mut out = if fine.cost <= b.cost { fine } else { b };
            // a pair of nearly collinear columns cancelling with large opposite gains lies in a
            // valley that falls towards their merging: try the pair closer together
            if gn.region.is_some() && cancel_ratio(&fr, &out) < CANCELLING {
                if let Some(st) = merge_pair(cfg, &out.p, &out.h, MERGE_FACTOR) {
                    let f = als_gn::fit_frame(&fr, &st, gn);
                    if f.reason != als_gn::StopReason::Degenerate && f.cost < out.cost {
                        out = f;
                    }
                }
            }
            out
        }
        None => {
            // no candidate at all (e.g. all-zero data): a degenerate fit from mid-cell
            let q = cfg.frame.point(
                0.5 * (ip.d_min + ip.d_max),
                0.5 * (ip.angle_min + ip.angle_max),
            );
            extract_paths(&fr, &sr, [q.x, q.y, 0.5 * (ip.v_min + ip.v_max)], k, gn)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo;
    use crate::geometry::ArrayFrame;
    use crate::testing::{paper_cfg, paper_init, paper_region, steered_x, two_building_scene};

    #[test]
    fn path_insertion_and_removal_are_inverse() {
        let p = vec![1.0, 2.0, 3.0, 0.4, 0.5, 60.0, 70.0];
        assert_eq!(remove_path(&p, 0), vec![1.0, 2.0, 3.0, 0.5, 70.0]);
        assert_eq!(remove_path(&p, 1), vec![1.0, 2.0, 3.0, 0.4, 60.0]);
        for j in 0..2 {
            let r = remove_path(&p, j);
            assert_eq!(insert_path(&r, j, p[3 + j], p[5 + j]), p);
        }
        assert_eq!(
            insert_path(&[1.0, 2.0, 3.0], 0, 0.7, 80.0),
            vec![1.0, 2.0, 3.0, 0.7, 80.0]
        );
    }

    #[test]
    fn moves_of_the_polish() {
        let cfg = paper_cfg(8, 8);
        let region = paper_region();
        let f = cfg.frame;
        let q = f.point(30.0, 60f64.to_radians());
        // an IDR path 0.5 m longer than the DR and 2° off: re-split, 2 × SPLITS.len() starts
        let p = vec![q.x, q.y, 4.0, 62f64.to_radians(), 2.0, 60.5, 100.0];
        let starts = split_starts(&cfg, &p, 0);
        assert_eq!(starts.len(), 2 * SPLITS.len());
        let mid = 0.5 * (60f64.to_radians().cos() + 62f64.to_radians().cos());
        for st in &starts {
            let los = f.line_of_sight(nalgebra::Vector2::new(st[0], st[1]));
            assert!((los.distance - 30.0).abs() < 1e-9);
            assert!((0.5 * (los.cos + st[3].cos()) - mid).abs() < 1e-12);
            assert!(st[5] >= 60.25 && st[6] == 100.0 && st[4] == 2.0 && st[2] == 4.0);
        }
        // the far path is not re-split
        assert!(split_starts(&cfg, &p, 1).is_empty());
        // aliasing moves: the other end of the sector
        let qe = f.point(30.0, region.angle_min);
        let pe = vec![qe.x, qe.y, 4.0, region.angle_max, 2.0, 61.0, 100.0];
        let a = dr_alias(&cfg, &pe, &region);
        let los = f.line_of_sight(nalgebra::Vector2::new(a[0], a[1]));
        assert!(
            (los.cos.acos() - region.angle_max).abs() < 1e-9 && (los.distance - 30.0).abs() < 1e-9
        );
        let b = idr_alias(&pe, 0, &region).unwrap();
        assert_eq!(b[3], region.angle_min);
        assert!(idr_alias(&pe, 1, &region).is_none());
    }

    #[test]
    fn confined_search_stays_in_the_region() {
        // A noise-free UE just outside the sector (8°) and one beyond the cell (53 m): the
        // confined search returns estimates inside, at the nearest boundary.
        let cfg = paper_cfg(8, 8);
        let ip = InitParams {
            extra_length: 110.0,
            ..paper_init()
        };
        let gn = GnParams {
            max_excess_length: 110.0,
            region: Some(paper_region()),
            ..GnParams::default()
        };
        let f = ArrayFrame::default();
        for (d, deg) in [(30.0, 8.0), (53.0, 100.0)] {
            let q = f.point(d, f64::to_radians(deg));
            let b = f.point(20.0, 120f64.to_radians());
            let l = q.norm() + (q - b).norm() + b.norm();
            let p = vec![q.x, q.y, 3.0, 120f64.to_radians(), l];
            let h = vec![
                c64::new(1.0 / (4.0 * d * d), 0.0),
                c64::new(0.0, 1.0 / (l * l)),
            ];
            let x = steered_x(&cfg, f64::to_radians(deg + 3.0), 2 + 99, 1.0);
            let y = echo::echo(&cfg, &x, &p, &h).unwrap();
            let fit = locate_proposed(&cfg, &x, &y, 1, None, &ip, &gn).unwrap();
            let los = f.line_of_sight(nalgebra::Vector2::new(fit.p[0], fit.p[1]));
            let ang = los.cos.acos();
            assert!(
                (5.0..=50.0).contains(&los.distance)
                    && (ip.angle_min..=ip.angle_max).contains(&ang),
                "{d} m {deg}°: {} m {}°",
                los.distance,
                ang.to_degrees()
            );
            assert!(
                (fit.p[..2]
                    .iter()
                    .zip(&p)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>())
                .sqrt()
                    < 3.5
            );
        }
    }

    #[test]
    fn auto_init_recovers_noise_free_two_path_scene() {
        let cfg = paper_cfg(8, 8);
        let (p, h) = two_building_scene();
        let x = steered_x(&cfg, 68f64.to_radians(), 1 + 99, 1.0);
        let y = echo::echo(&cfg, &x, &p, &h).unwrap();
        let fit = locate_proposed(
            &cfg,
            &x,
            &y,
            2,
            None,
            &InitParams::default(),
            &GnParams::default(),
        )
        .unwrap();
        assert!(
            (fit.p[0] - p[0]).abs() < 1e-6 && (fit.p[1] - p[1]).abs() < 1e-6,
            "{:?} vs {:?}",
            fit.p,
            p
        );
        assert!(
            (fit.p[2] - p[2]).abs() < 1e-6,
            "speed {} vs {}",
            fit.p[2],
            p[2]
        );
    }
}

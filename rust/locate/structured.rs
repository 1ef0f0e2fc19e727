//! The least squares and the normal equations of Algorithm 1 in structured (Gram) form.
//!
//! Column k of F(p) factorises over (n, m, r) (docs/model.md §4):
//!
//! `F_k[n,m,r] = D[m] · u[n,m] · E_k[n] B_k[n,r]`
//!
//! with `D[m] = e^{j2π f_d m T_sym}` (|D| = 1), `u[n,m] = a_n^H(φ) x_{n,m}`,
//! `E_k[n] = e^{−j2π f_n τ_k}` and `B_k[n,r] = b_n(θ_k)[r]`. Every column of the Jacobian
//! J = ∂(F h)/∂p is a sum of terms of the same shape `D[m] U[n,m] V[n,r]` with
//! `U ∈ {u, ∂u/∂cos φ, j ω_m u}` (ω_m = ∂ phase `D[m]`/∂v), so the inner product of two terms
//! separates:
//!
//! `Σ_{n,m,r} conj(D U V) · D U' V' = Σ_n (Σ_m conj(U) U') (Σ_r conj(V) V')`.
//!
//! FᴴF, Fᴴy, JᴴJ, FᴴJ and Jᴴr thus cost O(N_c (M + N_R)) per entry instead of O(N_c M N_R),
//! and F and J are never formed. The cost ‖y − F ĥ‖² is summed from the residual explicitly
//! (one pass, no storage): the shortcut ‖y‖² − Re(ĥᴴ Fᴴy) loses digits near an exact fit and,
//! worse, near merged paths (its error grows as ε cond(F)² ‖y‖² and has either sign), and the
//! cost decides which Levenberg–Marquardt steps are accepted. The demodulated residual the
//! normal equations need is Z_U(r) = Z_U(y) − (Σ_m conj(U) u) G, with no pass over r.
//! The dense F(p) and J of [`crate::echo`] remain the reference the tests check this against.
use crate::c64;
use crate::echo::FrameConfig;
use crate::kernels::{self, Split};
use crate::steering;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::reborrow::ReborrowMut;
use faer::traits::ComplexField;
use faer::{Mat, MatMut, MatRef, Par};
use nalgebra::Vector2;
use std::f64::consts::PI;

const ZERO: c64 = c64::new(0.0, 0.0);
const J: c64 = c64::new(0.0, 1.0);

/// F(p) counts as rank-deficient (two paths merged) when the smallest Cholesky pivot of FᴴF,
/// which is |R_kk| of a QR of F, falls below `RANK_TOL` × the largest. The Gram form resolves
/// pivots down to about √ε ≈ 1.5e-8 relative, hence 1e-7.
pub const RANK_TOL: f64 = 1e-7;

/// In-place Cholesky factor L (lower, column-major `n × n`, upper part zeroed) of the
/// Hermitian positive-definite `a`, with faer; false if `a` is not positive definite.
pub fn cholesky<T: ComplexField>(a: &mut [T], n: usize, buf: &mut MemBuffer) -> bool {
    let mut m = MatMut::from_column_major_slice_mut(a, n, n);
    let ok = cholesky_in_place(
        m.rb_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(buf),
        Default::default(),
    )
    .is_ok();
    for j in 1..n {
        for i in 0..j {
            m[(i, j)] = T::zero_impl();
        }
    }
    ok
}

/// x ← (L Lᴴ)⁻¹ x for the factor of [`cholesky`]; `x` is column-major `n × k`.
pub fn cholesky_solve<T: ComplexField>(l: &[T], n: usize, x: &mut [T], k: usize) {
    let l = MatRef::from_column_major_slice(l, n, n);
    let mut x = MatMut::from_column_major_slice_mut(x, n, k);
    solve_lower_triangular_in_place(l, x.rb_mut(), Par::Seq);
    solve_upper_triangular_in_place(l.adjoint(), x.rb_mut(), Par::Seq);
}

/// Scratch memory of a fit, reused across its evaluations (no allocation per iteration).
pub struct Scratch {
    split_a: Split,
    split_b: Split,
    coef: Vec<c64>,
    uu: [Vec<c64>; 3],
    w: Vec<c64>,
    zr: [Vec<c64>; 3],
    gam: Vec<c64>,
    beta: Vec<c64>,
    bg: Vec<c64>,
    bgv: Vec<c64>,
    bz: Vec<c64>,
    cst: Vec<c64>,
    phi: Vec<usize>,
    pairs_uu: Vec<[usize; 3]>,
    pairs_ug: Vec<[usize; 5]>,
    pairs_gg: Vec<[usize; 2]>,
    racc: Vec<f64>,
    gc: Vec<c64>,
    inner: Vec<c64>,
    rhs: Vec<c64>,
    chol_c: MemBuffer,
    chol_r: MemBuffer,
    k_max: usize,
}

impl Scratch {
    /// Scratch for states of up to `k_max` IDR paths (it grows if a larger K comes).
    pub fn new(k_max: usize) -> Self {
        let (nf, np) = (k_max + 1, 3 + 2 * k_max);
        Scratch {
            k_max,
            split_a: Split::default(),
            split_b: Split::default(),
            coef: Vec::new(),
            uu: Default::default(),
            w: Vec::new(),
            zr: Default::default(),
            gam: Vec::new(),
            beta: Vec::new(),
            bg: Vec::new(),
            bgv: Vec::new(),
            bz: Vec::new(),
            cst: Vec::new(),
            phi: Vec::new(),
            pairs_uu: Vec::new(),
            pairs_ug: Vec::new(),
            pairs_gg: Vec::new(),
            racc: Vec::new(),
            gc: Vec::new(),
            inner: Vec::new(),
            rhs: Vec::new(),
            chol_c: MemBuffer::new(cholesky_in_place_scratch::<c64>(
                nf,
                Par::Seq,
                Default::default(),
            )),
            chol_r: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                np,
                Par::Seq,
                Default::default(),
            )),
        }
    }

    /// The buffer for the real Cholesky factorisations of the Gauss–Newton step with `k`
    /// IDR paths.
    pub fn real_buffer(&mut self, k: usize) -> &mut MemBuffer {
        self.fit(k);
        &mut self.chol_r
    }

    /// Makes room for states with `k` IDR paths.
    fn fit(&mut self, k: usize) {
        if k > self.k_max {
            *self = Scratch::new(k);
        }
    }
}

/// `v` cleared and resized to `n` copies of `fill`, keeping its allocation.
#[inline]
fn reset<T: Copy>(v: &mut Vec<T>, n: usize, fill: T) -> &mut Vec<T> {
    v.clear();
    v.resize(n, fill);
    v
}

/// One frame: the data and the constants of its subcarriers and symbols.
pub struct Frame<'a> {
    pub cfg: &'a FrameConfig,
    pub y: &'a [c64],
    /// ‖y‖².
    pub ynorm: f64,
    /// x transposed to (N_c, N_T, M) and y, split for the kernels.
    xt: Split,
    ys: Split,
    freq: Vec<f64>,
    kap: Vec<f64>,
    /// κ_{n+1} − κ_n = 2π Δf d_A / c
    dkap: f64,
    ddop: Vec<f64>,
}

/// The least-squares fit at one state, with the factors the normal equations reuse.
#[derive(Debug, Clone, Default)]
pub struct Point {
    /// ĥ = argmin ‖y − F(p) h‖.
    pub h: Vec<c64>,
    /// ‖y − F(p) ĥ‖².
    pub cost: f64,
    cos: Vec<f64>,
    sin: Vec<f64>,
    tau: Vec<f64>,
    d_distance: Vector2<f64>,
    d_cos: Vector2<f64>,
    /// D[m]
    dop: Vec<c64>,
    /// conj(a_n(φ))[t], (N_c, N_T)
    ah: Vec<c64>,
    /// u[n,m], (N_c, M)
    u: Vec<c64>,
    /// D[m] u[n,m], (N_c, M)
    du: Vec<c64>,
    /// Σ_m |u[n,m]|², (N_c,)
    u2: Vec<f64>,
    /// E_k[n] B_k[n,r], (N_c, K+1, N_R)
    eb: Vec<c64>,
    /// Σ_k ĥ_k E_k[n] B_k[n,r], (N_c, N_R)
    g: Vec<c64>,
    /// Z_u(y)[n,r] = Σ_m conj(D[m] u[n,m]) y[n,m,r], (N_c, N_R)
    zy: Vec<c64>,
    /// FᴴF, then its Cholesky factor, column-major (K+1)²
    chol: Vec<c64>,
    /// Fᴴy
    fy: Vec<c64>,
}

impl Point {
    /// ‖f‖² of any one column of F at this point, N_R Σ_n Σ_m |u[n,m]|² (every column has the
    /// same norm: its other factors are unit-modulus).
    pub fn column_energy(&self) -> f64 {
        if self.u2.is_empty() {
            return 0.0;
        }
        let nr = self.zy.len() / self.u2.len();
        nr as f64 * self.u2.iter().sum::<f64>()
    }

    /// The demodulated residual `Σ_m conj(D[m] u[n,m]) r[n,m,r]` = Z_u(y) − (Σ_m |u|²) G,
    /// (N_c, N_R): the matched-filter input of the next IDR path search.
    pub fn demodulated_residual(&self) -> Vec<c64> {
        let nr = self.zy.len() / self.u2.len();
        self.zy
            .iter()
            .zip(&self.g)
            .enumerate()
            .map(|(i, (z, g))| z - g * self.u2[i / nr])
            .collect()
    }
}

impl<'a> Frame<'a> {
    /// The frame of data `y` and transmit block `x` (their shapes are the caller's to check).
    pub fn new(cfg: &'a FrameConfig, x: &'a [c64], y: &'a [c64]) -> Self {
        let freq: Vec<f64> = (0..cfg.n_sub).map(|n| cfg.freq(n)).collect();
        let kap = (0..cfg.n_sub).map(|n| cfg.kappa(n)).collect();
        let ddop = (0..cfg.n_sym)
            .map(|m| 2.0 * PI * 2.0 * cfg.carrier_hz / cfg.c * m as f64 * cfg.symbol_time_s)
            .collect();
        Frame {
            cfg,
            y,
            ynorm: y.iter().map(|z| z.norm_sqr()).sum(),
            xt: Split::from_complex(&kernels::transpose_inner(x, cfg.n_sub, cfg.n_sym, cfg.n_tx)),
            ys: Split::from_complex(y),
            freq,
            kap,
            dkap: steering::wavenumber(cfg.subcarrier_spacing_hz, cfg.spacing_m, cfg.c),
            ddop,
        }
    }

    /// out[n,r] = Σ_m conj(a[n,m]) y[n,m,r], (N_c, N_R), through the split scratch `sp`.
    fn demodulate_into(&self, a: &[c64], sp: &mut Split, out: &mut Vec<c64>) {
        let n = self.cfg.n_sub * self.cfg.n_rx;
        reset(&mut sp.re, n, 0.0);
        reset(&mut sp.im, n, 0.0);
        kernels::weighted_rows(sp, a, true, &self.ys, self.cfg.n_sym);
        out.clear();
        out.extend(sp.re.iter().zip(&sp.im).map(|(&r, &i)| c64::new(r, i)));
    }

    /// D[m], conj(a_n(φ))[t], u[n,m] = a_n^H(φ) x_{n,m}, D[m] u[n,m] and Σ_m |u|² into `pt`, at
    /// UE direction cos φ and speed v.
    fn modulation_into(&self, cos: f64, v: f64, pt: &mut Point, sp: &mut Split) {
        let cfg = self.cfg;
        let (ns, nm, nt) = (cfg.n_sub, cfg.n_sym, cfg.n_tx);
        let fd = cfg.doppler(v);
        pt.dop.clear();
        // D[m] = e^{j2π f_d m T_sym} by its recurrence over m
        pt.dop.extend(
            steering::powers(
                c64::new(1.0, 0.0),
                c64::cis(2.0 * PI * fd * cfg.symbol_time_s),
            )
            .take(nm),
        );
        reset(&mut pt.ah, ns * nt, ZERO);
        // the element ratio e^{+jκ_n cos φ} by its recurrence over n (as in `point_into`)
        let (mut step, dstep) = (
            steering::conj_element(self.kap[0], 1, cos),
            steering::conj_element(self.dkap, 1, cos),
        );
        for n in 0..ns {
            let ah = steering::powers(c64::new(1.0, 0.0), step);
            step *= dstep;
            pt.ah[n * nt..(n + 1) * nt]
                .iter_mut()
                .zip(ah)
                .for_each(|(o, a)| *o = a);
        }
        reset(&mut sp.re, ns * nm, 0.0);
        reset(&mut sp.im, ns * nm, 0.0);
        kernels::weighted_rows(sp, &pt.ah, false, &self.xt, nt);
        reset(&mut pt.u, ns * nm, ZERO);
        reset(&mut pt.du, ns * nm, ZERO);
        reset(&mut pt.u2, ns, 0.0);
        for n in 0..ns {
            for m in 0..nm {
                let i = n * nm + m;
                let u = c64::new(sp.re[i], sp.im[i]);
                pt.u[i] = u;
                pt.du[i] = pt.dop[m] * u;
                pt.u2[n] += u.norm_sqr();
            }
        }
    }

    /// `Σ_m conj(D[m] u[n,m]) y[n,m,r]` at the UE direction and speed of state `p`, (N_c, N_R).
    pub fn demodulated(&self, p: &[f64]) -> Vec<c64> {
        let los = self.cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        let mut pt = Point::default();
        let mut sp = Split::default();
        self.modulation_into(los.cos, p[2], &mut pt, &mut sp);
        let mut z = Vec::new();
        self.demodulate_into(&pt.du, &mut sp, &mut z);
        z
    }

    /// ‖y − F(p) ĥ‖² at `pt`, summed without storing the residual: the residual at (n, m, r)
    /// is y − D[m] u[n,m] G[n,r], summed per receive element r by the split kernel, then over r.
    fn residual_norm(&self, pt: &Point, gs: &mut Split, acc: &mut Vec<f64>) -> f64 {
        gs.re.clear();
        gs.im.clear();
        gs.re.extend(pt.g.iter().map(|z| z.re));
        gs.im.extend(pt.g.iter().map(|z| z.im));
        reset(acc, self.cfg.n_rx, 0.0);
        kernels::residual_sq(acc, &self.ys, &pt.du, gs, self.cfg.n_sym);
        acc.iter().sum()
    }

    /// The residual y − F(p) ĥ at `pt`, flattened (N_c, M, N_R) (for the tests; the fit only
    /// needs its norm, [`Frame::residual_norm`]).
    #[cfg(test)]
    pub fn residual(&self, pt: &Point) -> Vec<c64> {
        let (nm, nr) = (self.cfg.n_sym, self.cfg.n_rx);
        let mut out = Vec::with_capacity(self.y.len());
        for n in 0..self.cfg.n_sub {
            let gn = &pt.g[n * nr..(n + 1) * nr];
            for m in 0..nm {
                let c = pt.du[n * nm + m];
                let o = (n * nm + m) * nr;
                out.extend(self.y[o..o + nr].iter().zip(gn).map(|(y, g)| y - c * g));
            }
        }
        out
    }

    /// The least-squares fit at state `p` (length 3 + 2K, not checked for validity), or None
    /// when F(p) is numerically rank-deficient.
    pub fn point(&self, p: &[f64]) -> Option<Point> {
        let mut pt = Point::default();
        let mut ws = Scratch::new((p.len() - 3) / 2);
        self.point_into(p, &mut pt, &mut ws).then_some(pt)
    }

    /// [`Frame::point`] into `pt`, reusing its memory and `ws`; false when F(p) is
    /// numerically rank-deficient (then `pt` holds garbage).
    pub fn point_into(&self, p: &[f64], pt: &mut Point, ws: &mut Scratch) -> bool {
        let cfg = self.cfg;
        let k = (p.len() - 3) / 2;
        ws.fit(k);
        let (ns, nr, nf) = (cfg.n_sub, cfg.n_rx, k + 1);
        let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        for v in [&mut pt.cos, &mut pt.sin, &mut pt.tau] {
            v.clear();
        }
        pt.cos.push(los.cos);
        pt.sin.push((1.0 - los.cos * los.cos).max(0.0).sqrt());
        pt.tau.push(2.0 * los.distance / cfg.c);
        for i in 1..=k {
            pt.cos.push(p[2 + i].cos());
            pt.sin.push(p[2 + i].sin());
            pt.tau.push(p[2 + k + i] / cfg.c);
        }
        pt.d_distance = los.d_distance;
        pt.d_cos = los.d_cos;
        self.modulation_into(los.cos, p[2], pt, &mut ws.split_a);
        reset(&mut pt.eb, ns * nf * nr, ZERO);
        // E_i[n] = e^{−j2π f_n τ_i} and the element ratio e^{−jκ_n cos θ_i} by their
        // recurrences over n (f_n = (n + 1) Δf and κ_n are linear in n): two complex products
        // per subcarrier instead of two sines and cosines; the error grows as n ε
        for i in 0..nf {
            let delay_step = c64::cis(-2.0 * PI * cfg.subcarrier_spacing_hz * pt.tau[i]);
            let elem_step = steering::element(self.dkap, 1, pt.cos[i]);
            let (mut delay, mut elem) = (
                c64::cis(-2.0 * PI * self.freq[0] * pt.tau[i]),
                steering::element(self.kap[0], 1, pt.cos[i]),
            );
            for n in 0..ns {
                let eb = steering::powers(delay, elem);
                let out = &mut pt.eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                out.iter_mut().zip(eb).for_each(|(o, v)| *o = v);
                delay *= delay_step;
                elem *= elem_step;
            }
        }
        // FᴴF[i,l] = Σ_n (Σ_m |u|²) Σ_r conj(E_i B_i) E_l B_l, column-major
        reset(&mut pt.chol, nf * nf, ZERO);
        for i in 0..nf {
            for l in i..nf {
                let mut s = ZERO;
                for n in 0..ns {
                    let a = &pt.eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                    let b = &pt.eb[(n * nf + l) * nr..(n * nf + l + 1) * nr];
                    let d: c64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
                    s += d * pt.u2[n];
                }
                pt.chol[l * nf + i] = s;
                pt.chol[i * nf + l] = s.conj();
            }
        }
        if !cholesky(&mut pt.chol, nf, &mut ws.chol_c) {
            return false;
        }
        let (mut pmin, mut pmax) = (f64::INFINITY, 0.0f64);
        for i in 0..nf {
            let v = pt.chol[i * nf + i].re;
            pmin = pmin.min(v);
            pmax = pmax.max(v);
        }
        if !(pmin.is_finite() && pmax > 0.0 && pmin >= RANK_TOL * pmax) {
            return false;
        }
        let mut zy = std::mem::take(&mut pt.zy);
        self.demodulate_into(&pt.du, &mut ws.split_b, &mut zy);
        pt.zy = zy;
        // Fᴴy[i] = Σ_{n,r} conj(E_i B_i) Z_u(y), then ĥ = (FᴴF)⁻¹ Fᴴy
        reset(&mut pt.fy, nf, ZERO);
        for i in 0..nf {
            let mut s = ZERO;
            for n in 0..ns {
                let v = &pt.eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                for (a, b) in v.iter().zip(&pt.zy[n * nr..(n + 1) * nr]) {
                    s += a.conj() * b;
                }
            }
            pt.fy[i] = s;
        }
        pt.h.clear();
        pt.h.extend_from_slice(&pt.fy);
        cholesky_solve(&pt.chol, nf, &mut pt.h, 1);
        reset(&mut pt.g, ns * nr, ZERO);
        for n in 0..ns {
            let gn = &mut pt.g[n * nr..(n + 1) * nr];
            for (i, hv) in pt.h.iter().enumerate() {
                let v = &pt.eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                for (gv, e) in gn.iter_mut().zip(v) {
                    *gv += hv * e;
                }
            }
        }
        pt.cost = self.residual_norm(pt, &mut ws.split_a, &mut ws.racc);
        pt.cost.is_finite() && pt.h.iter().all(|v| v.re.is_finite() && v.im.is_finite())
    }

    /// The variable-projection normal equations at `pt`: A = Re(J_⊥ᴴ J_⊥), b = Re(J_⊥ᴴ r)
    /// with J_⊥ = (I − F (FᴴF)⁻¹ Fᴴ) J, J = ∂(F(p) ĥ)/∂p, in the order of p.
    pub fn normal_equations(&self, pt: &Point) -> (Mat<f64>, Mat<f64>) {
        let np = 3 + 2 * (pt.h.len() - 1);
        let mut ws = Scratch::new(pt.h.len() - 1);
        let (mut a, mut b) = (vec![0.0; np * np], vec![0.0; np]);
        self.normal_equations_into(pt, &mut ws, &mut a, &mut b);
        (
            Mat::from_fn(np, np, |i, j| a[j * np + i]),
            Mat::from_fn(np, 1, |i, _| b[i]),
        )
    }

    /// [`Frame::normal_equations`] into `a` (column-major np × np) and `b` (np), with `ws`.
    pub fn normal_equations_into(
        &self,
        pt: &Point,
        ws: &mut Scratch,
        a: &mut [f64],
        b: &mut [f64],
    ) {
        let cfg = self.cfg;
        assert!(!pt.h.is_empty(), "normal equations of an empty point");
        let k = pt.h.len() - 1;
        ws.fit(k);
        let (ns, nm, nt, nr, nf) = (cfg.n_sub, cfg.n_sym, cfg.n_tx, cfg.n_rx, k + 1);
        let np = 3 + 2 * k;
        // the three U factors: u, ∂u/∂cos φ, j ω_m u
        reset(&mut ws.coef, ns * nt, ZERO);
        for n in 0..ns {
            for t in 0..nt {
                ws.coef[n * nt + t] = pt.ah[n * nt + t] * (J * (self.kap[n] * t as f64));
            }
        }
        let sp = &mut ws.split_a;
        reset(&mut sp.re, ns * nm, 0.0);
        reset(&mut sp.im, ns * nm, 0.0);
        kernels::weighted_rows(sp, &ws.coef, false, &self.xt, nt);
        let [u_, du_dcos, u_jw] = &mut ws.uu;
        u_.clear();
        u_.extend_from_slice(&pt.u);
        du_dcos.clear();
        du_dcos.extend(sp.re.iter().zip(&sp.im).map(|(&r, &i)| c64::new(r, i)));
        reset(u_jw, ns * nm, ZERO);
        for n in 0..ns {
            for m in 0..nm {
                u_jw[n * nm + m] = pt.u[n * nm + m] * (J * self.ddop[m]);
            }
        }
        // W[n][a][b] = Σ_m conj(U_a) U_b, from U_2 = j ω_m u: W_00 = Σ|u|², W_02 = j Σ ω|u|²,
        // W_22 = Σ ω²|u|², W_01 = Σ conj(u) U_1, W_11 = Σ |U_1|², W_12 = j conj(Σ ω conj(u) U_1)
        let w = reset(&mut ws.w, ns * 9, ZERO);
        for n in 0..ns {
            let (mut s00, mut s02, mut s22, mut s11) = (0.0, 0.0, 0.0, 0.0);
            let (mut s01, mut s12) = (ZERO, ZERO);
            for m in 0..nm {
                let (u, d, om) = (pt.u[n * nm + m], ws.uu[1][n * nm + m], self.ddop[m]);
                let uu = u.norm_sqr();
                s00 += uu;
                s02 += uu * om;
                s22 += uu * (om * om);
                s11 += d.norm_sqr();
                let x = u.conj() * d;
                s01 += x;
                s12 += x * om;
            }
            let wn = &mut w[n * 9..(n + 1) * 9];
            let (w02, w12) = (J * s02, J * s12.conj());
            wn[0] = c64::new(s00, 0.0);
            wn[1] = s01;
            wn[2] = w02;
            wn[3] = s01.conj();
            wn[4] = c64::new(s11, 0.0);
            wn[5] = w12;
            wn[6] = w02.conj();
            wn[7] = w12.conj();
            wn[8] = c64::new(s22, 0.0);
        }
        // demodulated residuals Z_a(r) = Z_a(y) − W[a][0] G
        ws.zr[0].clear();
        ws.zr[0].extend_from_slice(&pt.zy);
        for a in 1..3 {
            // the demodulation coefficient D[m] U_a[n,m]
            reset(&mut ws.coef, ns * nm, ZERO);
            for n in 0..ns {
                for m in 0..nm {
                    ws.coef[n * nm + m] = pt.dop[m] * ws.uu[a][n * nm + m];
                }
            }
            let mut z = std::mem::take(&mut ws.zr[a]);
            self.demodulate_into(&ws.coef, &mut ws.split_b, &mut z);
            ws.zr[a] = z;
        }
        for (a, z) in ws.zr.iter_mut().enumerate() {
            for n in 0..ns {
                let wa0 = ws.w[n * 9 + a * 3];
                for r in 0..nr {
                    z[n * nr + r] -= wa0 * pt.g[n * nr + r];
                }
            }
        }
        // The terms D U_a V: F_0..F_K, then ∂/∂d, ∂/∂cos φ (two terms), ∂/∂v, ∂/∂θ_i, ∂/∂L_i.
        // All but the two G terms have U = u and V = α(n) · (E_k B_k or r E_k B_k), so their
        // inner products over r come from the moments Σ_r r^q conj(E_k B_k) E_l B_l, q = 0, 1, 2.
        let nterm = 3 * k + 5;
        let ua = |t: usize| -> usize {
            if t == k + 3 {
                1
            } else if t == k + 4 {
                2
            } else {
                0
            }
        };
        // basis index of each u-term: path k for E_k B_k, nf + k for r E_k B_k (MAX: a G term)
        let basis = |t: usize| -> usize {
            if t < nf {
                t
            } else if t == k + 1 {
                0
            } else if t == k + 2 {
                nf
            } else if t <= k + 4 {
                usize::MAX
            } else if t <= 2 * k + 4 {
                nf + (t - k - 4)
            } else {
                t - 2 * k - 4
            }
        };
        let nb = 2 * nf;
        // α_t(n) = c_t φ_t(n): a constant c_t and a real factor φ_t(n) ∈ {1, f_n, κ_n} (its
        // index 0, 1, 2 in `fac` below; 1 for the F terms, and unused for the two G terms). The
        // sums over n then run on real multiples of the moments, and the constants come in once.
        let cst = reset(&mut ws.cst, nterm, c64::new(1.0, 0.0));
        let phi = reset(&mut ws.phi, nterm, 0);
        cst[k + 1] = pt.h[0] * (-J * (4.0 * PI / cfg.c));
        phi[k + 1] = 1;
        cst[k + 2] = pt.h[0] * -J;
        phi[k + 2] = 2;
        for i in 1..=k {
            cst[k + 4 + i] = pt.h[i] * (J * pt.sin[i]);
            phi[k + 4 + i] = 2;
            cst[2 * k + 4 + i] = pt.h[i] * (-J * (2.0 * PI / cfg.c));
            phi[2 * k + 4 + i] = 1;
        }
        // the pairs s ≤ t of terms, by kind: (slot s·nterm + t, then the indices each kind reads)
        ws.pairs_uu.clear();
        ws.pairs_ug.clear();
        ws.pairs_gg.clear();
        for s in 0..nterm {
            let bs = basis(s);
            for t in s..nterm {
                let slot = s * nterm + t;
                match (bs, basis(t)) {
                    (usize::MAX, usize::MAX) => ws.pairs_gg.push([slot, ua(s) * 3 + ua(t)]),
                    // ⟨u-term, G-term⟩: W[0][a] φ_s ⟨basis_s, G⟩ (conj(c_s) at the end)
                    (bs, usize::MAX) => ws.pairs_ug.push([slot, ua(t), phi[s], bs, 0]),
                    // ⟨G-term, u-term⟩: W[a][0] φ_t ⟨G, basis_t⟩ (c_t at the end)
                    (usize::MAX, bt) => ws.pairs_ug.push([slot, ua(s) * 3, phi[t], bt, 1]),
                    (bs, bt) => {
                        let (a, b) = (phi[s].min(phi[t]), phi[s].max(phi[t]));
                        // index of the product φ_a φ_b, a ≤ b, in `scal`
                        let q = [[0, 1, 2], [1, 3, 4], [2, 4, 5]][a][b];
                        ws.pairs_uu.push([slot, q, bs * nb + bt]);
                    }
                }
            }
        }
        let gam = reset(&mut ws.gam, nterm * nterm, ZERO);
        let beta = reset(&mut ws.beta, nterm, ZERO);
        let bg = reset(&mut ws.bg, nb * nb, ZERO);
        let bgv = reset(&mut ws.bgv, nb, ZERO);
        let bz = reset(&mut ws.bz, nb, ZERO);
        for n in 0..ns {
            let eb = &pt.eb[n * nf * nr..(n + 1) * nf * nr];
            let z0 = &ws.zr[0][n * nr..(n + 1) * nr];
            // moments and the inner products with the residual
            for i in 0..nf {
                let ei = &eb[i * nr..(i + 1) * nr];
                for l in i..nf {
                    let el = &eb[l * nr..(l + 1) * nr];
                    let (mut m0, mut m1, mut m2) = (ZERO, ZERO, ZERO);
                    for r in 0..nr {
                        let v = ei[r].conj() * el[r];
                        let rf = r as f64;
                        m0 += v;
                        m1 += v * rf;
                        m2 += v * (rf * rf);
                    }
                    for (bi, bl, m) in [
                        (i, l, m0),
                        (i, nf + l, m1),
                        (nf + i, l, m1),
                        (nf + i, nf + l, m2),
                    ] {
                        bg[bi * nb + bl] = m;
                        bg[bl * nb + bi] = m.conj();
                    }
                }
                let (mut a0, mut a1) = (ZERO, ZERO);
                for r in 0..nr {
                    let v = ei[r].conj() * z0[r];
                    a0 += v;
                    a1 += v * r as f64;
                }
                bz[i] = a0;
                bz[nf + i] = a1;
            }
            // ⟨basis, G⟩ and ‖G‖², with G = Σ_l h_l E_l B_l
            for bb in 0..nb {
                bgv[bb] = (0..nf).map(|l| bg[bb * nb + l] * pt.h[l]).sum();
            }
            let gg: f64 = (0..nf).map(|i| (pt.h[i].conj() * bgv[i]).re).sum();
            let fac = [1.0, self.freq[n], self.kap[n]];
            let wn = &ws.w[n * 9..(n + 1) * 9];
            // W[0][0] = Σ_m |u|² is real
            let w0 = wn[0].re;
            let scal = [
                w0,
                w0 * fac[1],
                w0 * fac[2],
                w0 * (fac[1] * fac[1]),
                w0 * (fac[1] * fac[2]),
                w0 * (fac[2] * fac[2]),
            ];
            for &[slot, q, idx] in &ws.pairs_uu {
                gam[slot] += bg[idx] * scal[q];
            }
            for &[slot, w, ph, bb, adj] in &ws.pairs_ug {
                let v = if adj == 0 { bgv[bb] } else { bgv[bb].conj() };
                gam[slot] += wn[w] * (v * fac[ph]);
            }
            for &[slot, w] in &ws.pairs_gg {
                gam[slot] += wn[w] * gg;
            }
            let gn = &pt.g[n * nr..(n + 1) * nr];
            for s in 0..nterm {
                beta[s] += match basis(s) {
                    usize::MAX => {
                        let za = &ws.zr[ua(s)][n * nr..(n + 1) * nr];
                        gn.iter().zip(za).map(|(g, z)| g.conj() * z).sum()
                    }
                    bb => bz[bb] * fac[phi[s]],
                };
            }
        }
        // the constants: conj(c_s) c_t on ⟨u, u⟩, conj(c_s) on ⟨u, G⟩ and ⟨u, r⟩, c_t on ⟨G, u⟩
        for &[slot, _, _] in &ws.pairs_uu {
            let (s, t) = (slot / nterm, slot % nterm);
            gam[slot] *= cst[s].conj() * cst[t];
        }
        for &[slot, _, _, _, adj] in &ws.pairs_ug {
            let (s, t) = (slot / nterm, slot % nterm);
            gam[slot] *= if adj == 0 { cst[s].conj() } else { cst[t] };
        }
        for s in 0..nterm {
            if basis(s) != usize::MAX {
                beta[s] *= cst[s].conj();
            }
        }
        for s in 0..nterm {
            for t in 0..s {
                gam[s * nterm + t] = gam[t * nterm + s].conj();
            }
        }
        // columns as real combinations of terms: F_i, then p = (x, y, v, θ, L)
        let ncol = nf + np;
        let col_terms = |c: usize| -> ([(usize, f64); 3], usize) {
            let mut out = [(0, 0.0); 3];
            if c < nf {
                out[0] = (c, 1.0);
                return (out, 1);
            }
            let j = c - nf;
            match j {
                0 | 1 => {
                    let (dd, dc) = if j == 0 {
                        (pt.d_distance.x, pt.d_cos.x)
                    } else {
                        (pt.d_distance.y, pt.d_cos.y)
                    };
                    out = [(k + 1, dd), (k + 2, dc), (k + 3, dc)];
                    (out, 3)
                }
                2 => {
                    out[0] = (k + 4, 1.0);
                    (out, 1)
                }
                _ => {
                    out[0] = (k + 2 + j, 1.0);
                    (out, 1)
                }
            }
        };
        // the Gram matrix of the columns (F | J) and their inner products with r
        let gc = reset(&mut ws.gc, ncol * ncol, ZERO);
        let inner = reset(&mut ws.inner, ncol, ZERO);
        for ca in 0..ncol {
            let (ta, na) = col_terms(ca);
            for cb in ca..ncol {
                let (tb, nb2) = col_terms(cb);
                let mut s = ZERO;
                for &(i, ci) in &ta[..na] {
                    for &(j, cj) in &tb[..nb2] {
                        s += gam[i * nterm + j] * (ci * cj);
                    }
                }
                gc[ca * ncol + cb] = s;
                gc[cb * ncol + ca] = s.conj();
            }
            inner[ca] = ta[..na].iter().map(|&(i, ci)| beta[i] * ci).sum();
        }
        // X = (FᴴF)⁻¹ [FᴴJ | Fᴴr], column-major nf × (np + 1), with the point's factor
        let rhs = reset(&mut ws.rhs, nf * (np + 1), ZERO);
        for j in 0..=np {
            for i in 0..nf {
                rhs[j * nf + i] = if j < np {
                    gc[i * ncol + nf + j]
                } else {
                    inner[i]
                };
            }
        }
        cholesky_solve(&pt.chol, nf, rhs, np + 1);
        // A = Re(JᴴJ − (FᴴJ)ᴴ X), symmetric; b = Re(Jᴴr − (FᴴJ)ᴴ X_r)
        for i in 0..np {
            for j in i..np {
                let mut s = gc[(nf + i) * ncol + nf + j];
                for l in 0..nf {
                    s -= gc[l * ncol + nf + i].conj() * rhs[j * nf + l];
                }
                a[j * np + i] = s.re;
                a[i * np + j] = s.re;
            }
            let mut s = inner[nf + i];
            for l in 0..nf {
                s -= gc[l * ncol + nf + i].conj() * rhs[np * nf + l];
            }
            b[i] = s.re;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::{self};
    use crate::locate::als_gn;
    use crate::testing::{
        paper_cfg, test_frame, test_state, test_x, uniform_noise as noisy, TestFrame,
    };

    /// The dense normal equations: F and J formed, J projected by the QR of F.
    fn dense(
        cfg: &FrameConfig,
        x: &[c64],
        y: &[c64],
        p: &[f64],
    ) -> (als_gn::LsFit, Mat<f64>, Mat<f64>) {
        let f = echo::columns(cfg, x, p).unwrap();
        let ls = als_gn::least_squares(&f, y).unwrap();
        let (_, jac0) = echo::columns_and_jacobian(cfg, x, p, &ls.h).unwrap();
        let jac = &jac0 - &ls.q * (ls.q.adjoint() * &jac0);
        let r = Mat::<c64>::from_fn(y.len(), 1, |i, _| ls.resid[i]);
        let jhj = jac.adjoint() * &jac;
        let jhr = jac.adjoint() * &r;
        let np = p.len();
        let a = Mat::<f64>::from_fn(np, np, |i, j| 0.5 * (jhj[(i, j)].re + jhj[(j, i)].re));
        let b = Mat::<f64>::from_fn(np, 1, |i, _| jhr[(i, 0)].re);
        (ls, a, b)
    }

    /// A state with `k` IDR paths (the shared test scene, truncated or extended) and its gains.
    fn state_k(k: usize) -> (Vec<f64>, Vec<c64>) {
        let (p, h) = test_state();
        let mut th = vec![p[3], p[4], 0.9, 2.6];
        let mut ln = vec![p[5], p[6], 78.0, 61.5];
        let mut hs = vec![h[1], h[2], c64::new(1e-4, 2e-4), c64::new(-2e-4, 5e-5)];
        th.truncate(k);
        ln.truncate(k);
        hs.truncate(k);
        let mut out = p[..3].to_vec();
        out.extend(th);
        out.extend(ln);
        (out, [vec![h[0]], hs].concat())
    }

    /// Compares the structured least squares and normal equations with the dense ones at
    /// state `q` of data `y`; `tol` relative (ĥ to ‖ĥ_0‖, A to √(A_ii A_jj), b to √(A_ii cost)).
    fn compare(cfg: &FrameConfig, x: &[c64], y: &[c64], q: &[f64], tol: f64, what: &str) {
        let (ls, a0, b0) = dense(cfg, x, y, q);
        let fr = Frame::new(cfg, x, y);
        let pt = fr.point(q).unwrap();
        let hs = ls.h[0].norm();
        for i in 0..ls.h.len() {
            assert!((pt.h[i] - ls.h[i]).norm() <= tol * hs, "{what}: h[{i}]");
        }
        assert!((pt.cost - ls.cost).abs() <= tol * ls.cost, "{what}: cost");
        for (a, b) in fr.residual(&pt).iter().zip(&ls.resid) {
            assert!((a - b).norm() <= tol * hs, "{what}: residual");
        }
        // the demodulated residual against the dense residual, demodulated here
        let dz = pt.demodulated_residual();
        let fd = cfg.doppler(q[2]);
        let mut want = vec![c64::new(0.0, 0.0); dz.len()];
        for n in 0..cfg.n_sub {
            for m in 0..cfg.n_sym {
                let d = c64::cis(2.0 * PI * fd * m as f64 * cfg.symbol_time_s);
                let c = (d * pt.u[n * cfg.n_sym + m]).conj();
                for r in 0..cfg.n_rx {
                    want[n * cfg.n_rx + r] += c * ls.resid[(n * cfg.n_sym + m) * cfg.n_rx + r];
                }
            }
        }
        let scale = want.iter().map(|z| z.norm()).fold(0.0, f64::max);
        for (a, b) in dz.iter().zip(&want) {
            assert!(
                (a - b).norm() <= 100.0 * tol * scale,
                "{what}: demodulated residual"
            );
        }
        let (a, b) = fr.normal_equations(&pt);
        let np = q.len();
        for i in 0..np {
            let bs = (a0[(i, i)] * ls.cost).sqrt();
            assert!(
                (b[(i, 0)] - b0[(i, 0)]).abs() <= 1e3 * tol * bs,
                "{what}: b[{i}] {} vs {}",
                b[(i, 0)],
                b0[(i, 0)]
            );
            for j in 0..np {
                let scale = (a0[(i, i)] * a0[(j, j)]).sqrt();
                assert!(
                    (a[(i, j)] - a0[(i, j)]).abs() <= 10.0 * tol * scale,
                    "{what}: A[{i},{j}] {} vs {}",
                    a[(i, j)],
                    a0[(i, j)]
                );
            }
        }
    }

    #[test]
    fn matches_the_dense_least_squares_and_normal_equations() {
        for (nt, nr) in [(8, 8), (4, 4), (3, 5)] {
            let cfg = paper_cfg(nt, nr);
            for k in 0..=3 {
                for seed in 0..3u64 {
                    let x = test_x(&cfg, seed);
                    let (mut p, h) = state_k(k);
                    p[0] += 0.3 * seed as f64;
                    p[2] -= 0.7 * seed as f64;
                    let y = noisy(&echo::echo(&cfg, &x, &p, &h).unwrap(), 3e-4, seed);
                    // evaluate off the truth, so the residual and the gradient are not small
                    let mut q = p.clone();
                    q[0] += 0.21;
                    q[1] -= 0.13;
                    q[2] += 0.8;
                    for i in 0..k {
                        q[3 + i] -= 0.01 * (i + 1) as f64;
                        q[3 + k + i] += 0.4;
                    }
                    compare(
                        &cfg,
                        &x,
                        &y,
                        &q,
                        1e-11,
                        &format!("{nt}+{nr} K={k} seed {seed}"),
                    );
                }
            }
        }
    }

    #[test]
    fn matches_the_dense_form_on_a_full_band_frame() {
        // 128 subcarriers and 14 symbols: the recurrences of E_k[n], the element ratios and D[m]
        // (docs/model.md §4 step 1) run over a whole band and hold the dense tolerance
        let cfg = FrameConfig {
            n_sub: 128,
            n_sym: 14,
            ..paper_cfg(4, 4)
        };
        let x = test_x(&cfg, 5);
        let (p, h) = state_k(2);
        let y = noisy(&echo::echo(&cfg, &x, &p, &h).unwrap(), 3e-4, 5);
        let mut q = p.clone();
        q[0] += 0.21;
        q[2] += 0.8;
        q[4] -= 0.02;
        compare(&cfg, &x, &y, &q, 1e-11, "4+4, 128 subcarriers, K=2");
    }

    #[test]
    fn matches_the_dense_path_near_merged_paths() {
        // two IDR paths 1e-3 rad and 0.02 m apart: F is ill-conditioned (the last Cholesky pivot
        // is below 1e-2 of the first, checked below) but above RANK_TOL; the Gram form loses
        // about cond(F)² ε of ĥ
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 1);
        let (mut p, h) = state_k(2);
        p[4] = p[3] + 1e-3;
        p[6] = p[5] + 0.02;
        let y = noisy(&echo::echo(&cfg, &x, &p, &h).unwrap(), 3e-4, 9);
        let mut q = p.clone();
        q[0] += 0.1;
        q[2] += 0.5;
        let pt = Frame::new(&cfg, &x, &y).point(&q).unwrap();
        let ratio = pt.chol[8].re / pt.chol[0].re;
        assert!(ratio < 1e-2 && ratio > RANK_TOL, "pivot ratio {ratio}");
        compare(&cfg, &x, &y, &q, 1e-6, "near-merged");
    }

    #[test]
    fn merged_paths_are_rank_deficient() {
        let TestFrame { cfg, x, p, y, .. } = test_frame(4, 2);
        let fr = Frame::new(&cfg, &x, &y);
        assert!(fr.point(&p).is_some());
        let mut pd = p.clone();
        pd[4] = pd[3];
        pd[6] = pd[5];
        assert!(fr.point(&pd).is_none());
    }
}

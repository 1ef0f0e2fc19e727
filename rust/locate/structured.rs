//! The least squares and the normal equations of Algorithm 1 in structured (Gram) form.
//!
//! Column k of F(p) factorises over (n, m, r) (MODEL.md §4):
//!
//! `F_k[n,m,r] = D[m] · u[n,m] · E_k[n] B_k[n,r]`
//!
//! with `D[m] = e^{j2π f_d m T_sym}` (|D| = 1), `u[n,m] = a_n^H(φ) x_{n,m}`,
//! `E_k[n] = e^{−j2π f_n τ_k}` and `B_k[n,r] = b_n(θ_k)[r]`. Every column of the Jacobian
//! J = ∂(F h)/∂p is a sum of terms of the same shape `D[m] U[n,m] V[n,r]` with
//! `U ∈ {u, ∂u/∂cos φ, j ω_m u}` (ω_m = ∂ phase D[m]/∂v), so the inner product of two terms
//! separates:
//!
//! `Σ_{n,m,r} conj(D U V) · D U' V' = Σ_n (Σ_m conj(U) U') (Σ_r conj(V) V')`.
//!
//! FᴴF, Fᴴy, JᴴJ, FᴴJ and Jᴴr thus cost O(N_c (M + N_R)) per entry instead of O(N_c M N_R),
//! and F and J are never formed. The cost is ‖y‖² − Re(ĥᴴ Fᴴy); when it falls below
//! `EXPLICIT_BELOW` ‖y‖² (near an exact fit, where that difference loses digits) the residual
//! r = y − F ĥ is formed and its norm taken instead. The demodulated residual the normal
//! equations need is Z_U(r) = Z_U(y) − (Σ_m conj(U) u) G, with no pass over r.
//! The dense F(p) and J of [`crate::echo`] remain the reference the tests check this against.
use crate::c64;
use crate::echo::FrameConfig;
use crate::kernels::{self, Split};
use crate::steering::wavenumber;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::Vector2;
use std::f64::consts::PI;

const ZERO: c64 = c64::new(0.0, 0.0);
const J: c64 = c64::new(0.0, 1.0);

/// F(p) counts as rank-deficient (two paths merged) when the smallest Cholesky pivot of FᴴF,
/// which is |R_kk| of a QR of F, falls below `RANK_TOL` × the largest. The Gram form resolves
/// pivots down to about √ε ≈ 1.5e-8 relative, hence 1e-7.
pub const RANK_TOL: f64 = 1e-7;

/// Relative cost below which the residual is formed explicitly (see the module docs).
const EXPLICIT_BELOW: f64 = 1e-6;

/// One frame: the data and the constants of its subcarriers and symbols.
pub struct Frame<'a> {
    pub cfg: &'a FrameConfig,
    pub x: &'a [c64],
    pub y: &'a [c64],
    /// ‖y‖².
    pub ynorm: f64,
    /// x transposed to (N_c, N_T, M) and y, split for the kernels.
    xt: Split,
    ys: Split,
    freq: Vec<f64>,
    kap: Vec<f64>,
    ddop: Vec<f64>,
}

/// The least-squares fit at one state, with the factors the normal equations reuse.
#[derive(Debug, Clone)]
pub struct Point {
    /// ĥ = argmin ‖y − F(p) h‖.
    pub h: Vec<c64>,
    /// ‖y − F(p) ĥ‖².
    pub cost: f64,
    sin: Vec<f64>,
    d_distance: Vector2<f64>,
    d_cos: Vector2<f64>,
    /// D[m]
    dop: Vec<c64>,
    /// conj(a_n(φ))[t], (N_c, N_T)
    ah: Vec<c64>,
    /// u[n,m], (N_c, M)
    u: Vec<c64>,
    /// Σ_m |u[n,m]|², (N_c,)
    u2: Vec<f64>,
    /// E_k[n] B_k[n,r], (N_c, K+1, N_R)
    eb: Vec<c64>,
    /// Σ_k ĥ_k E_k[n] B_k[n,r], (N_c, N_R)
    g: Vec<c64>,
    /// Z_u(y)[n,r] = Σ_m conj(D[m] u[n,m]) y[n,m,r], (N_c, N_R)
    zy: Vec<c64>,
    /// Cholesky factor of FᴴF
    chol: Mat<c64>,
}

impl Point {
    /// The demodulated residual Σ_m conj(D[m] u[n,m]) r[n,m,r] = Z_u(y) − (Σ_m |u|²) G,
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
        let kap = freq
            .iter()
            .map(|f| wavenumber(cfg.carrier_hz + f, cfg.spacing_m, cfg.c))
            .collect();
        let ddop = (0..cfg.n_sym)
            .map(|m| 2.0 * PI * 2.0 * cfg.carrier_hz / cfg.c * m as f64 * cfg.symbol_time_s)
            .collect();
        Frame {
            cfg,
            x,
            y,
            ynorm: y.iter().map(|z| z.norm_sqr()).sum(),
            xt: Split::from_complex(&kernels::transpose_inner(x, cfg.n_sub, cfg.n_sym, cfg.n_tx)),
            ys: Split::from_complex(y),
            freq,
            kap,
            ddop,
        }
    }

    /// Σ_m conj(D[m] U[n,m]) y[n,m,r], (N_c, N_R).
    fn demodulate(&self, dop: &[c64], uu: &[c64]) -> Vec<c64> {
        let nm = self.cfg.n_sym;
        let a: Vec<c64> = uu
            .chunks_exact(nm)
            .flat_map(|row| row.iter().zip(dop).map(|(u, d)| d * u))
            .collect();
        let mut z = Split::zeros(self.cfg.n_sub * self.cfg.n_rx);
        kernels::weighted_rows(&mut z, &a, true, &self.ys, nm);
        z.to_complex()
    }

    /// v[i] = Σ_{n,r} conj(E_i B_i)[n,r] z[n,r]: Fᴴ data from its demodulation z.
    fn project(&self, eb: &[c64], nf: usize, z: &[c64]) -> Mat<c64> {
        let nr = self.cfg.n_rx;
        Mat::from_fn(nf, 1, |i, _| {
            let mut s = ZERO;
            for n in 0..self.cfg.n_sub {
                let v = &eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                for (a, b) in v.iter().zip(&z[n * nr..(n + 1) * nr]) {
                    s += a.conj() * b;
                }
            }
            s
        })
    }

    /// The residual y − F(p) ĥ at `pt`, flattened (N_c, M, N_R).
    pub fn residual(&self, pt: &Point) -> Vec<c64> {
        let (nm, nr) = (self.cfg.n_sym, self.cfg.n_rx);
        let mut out = Vec::with_capacity(self.y.len());
        for n in 0..self.cfg.n_sub {
            let gn = &pt.g[n * nr..(n + 1) * nr];
            for m in 0..nm {
                let c = pt.dop[m] * pt.u[n * nm + m];
                let o = (n * nm + m) * nr;
                out.extend(self.y[o..o + nr].iter().zip(gn).map(|(y, g)| y - c * g));
            }
        }
        out
    }

    /// D[m] and u[n,m] = a_n^H(φ) x_{n,m} (with conj(a_n(φ)) and Σ_m |u|²) at UE direction
    /// cos φ and speed v.
    fn modulation(&self, cos: f64, v: f64) -> (Vec<c64>, Vec<c64>, Vec<c64>, Vec<f64>) {
        let cfg = self.cfg;
        let (ns, nm, nt) = (cfg.n_sub, cfg.n_sym, cfg.n_tx);
        let fd = cfg.doppler(v);
        let dop: Vec<c64> = (0..nm)
            .map(|m| c64::cis(2.0 * PI * fd * m as f64 * cfg.symbol_time_s))
            .collect();
        let mut ah = vec![ZERO; ns * nt];
        for n in 0..ns {
            let step = c64::cis(self.kap[n] * cos);
            let mut a = c64::new(1.0, 0.0);
            for t in 0..nt {
                ah[n * nt + t] = a;
                a *= step;
            }
        }
        let mut us = Split::zeros(ns * nm);
        kernels::weighted_rows(&mut us, &ah, false, &self.xt, nt);
        let u = us.to_complex();
        let u2 = (0..ns)
            .map(|n| u[n * nm..(n + 1) * nm].iter().map(|v| v.norm_sqr()).sum())
            .collect();
        (dop, ah, u, u2)
    }

    /// Σ_m conj(D[m] u[n,m]) y[n,m,r] at the UE direction and speed of state `p`, (N_c, N_R).
    pub fn demodulated(&self, p: &[f64]) -> Vec<c64> {
        let los = self.cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        let (dop, _, u, _) = self.modulation(los.cos, p[2]);
        self.demodulate(&dop, &u)
    }

    /// The least-squares fit at state `p` (length 3 + 2K, not checked for validity), or None
    /// when F(p) is numerically rank-deficient.
    pub fn point(&self, p: &[f64]) -> Option<Point> {
        let cfg = self.cfg;
        let k = (p.len() - 3) / 2;
        let (ns, nr, nf) = (cfg.n_sub, cfg.n_rx, k + 1);
        let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
        let mut cos = Vec::with_capacity(nf);
        let mut sin = Vec::with_capacity(nf);
        let mut tau = Vec::with_capacity(nf);
        cos.push(los.cos);
        sin.push((1.0 - los.cos * los.cos).max(0.0).sqrt());
        tau.push(2.0 * los.distance / cfg.c);
        for i in 1..=k {
            cos.push(p[2 + i].cos());
            sin.push(p[2 + i].sin());
            tau.push(p[2 + k + i] / cfg.c);
        }
        let (dop, ah, u, u2) = self.modulation(los.cos, p[2]);
        let mut eb = vec![ZERO; ns * nf * nr];
        for n in 0..ns {
            let kap = self.kap[n];
            for i in 0..nf {
                let step = c64::cis(-kap * cos[i]);
                let mut v = c64::cis(-2.0 * PI * self.freq[n] * tau[i]);
                for e in &mut eb[(n * nf + i) * nr..(n * nf + i + 1) * nr] {
                    *e = v;
                    v *= step;
                }
            }
        }
        // FᴴF[i,l] = Σ_n (Σ_m |u|²) Σ_r conj(E_i B_i) E_l B_l
        let mut gram = Mat::<c64>::zeros(nf, nf);
        for i in 0..nf {
            for l in i..nf {
                let mut s = ZERO;
                for n in 0..ns {
                    let a = &eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                    let b = &eb[(n * nf + l) * nr..(n * nf + l + 1) * nr];
                    let d: c64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
                    s += d * u2[n];
                }
                gram[(i, l)] = s;
                gram[(l, i)] = s.conj();
            }
        }
        let llt = gram.llt(Side::Lower).ok()?;
        let chol = llt.L().to_owned();
        let piv: Vec<f64> = (0..nf).map(|i| chol[(i, i)].re).collect();
        let (pmin, pmax) = piv
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        if !(pmin.is_finite() && pmax > 0.0 && pmin >= RANK_TOL * pmax) {
            return None;
        }
        let zy = self.demodulate(&dop, &u);
        let fy = self.project(&eb, nf, &zy);
        let hm = llt.solve(&fy);
        let h: Vec<c64> = (0..nf).map(|i| hm[(i, 0)]).collect();
        let mut g = vec![ZERO; ns * nr];
        for n in 0..ns {
            let gn = &mut g[n * nr..(n + 1) * nr];
            for (i, hv) in h.iter().enumerate() {
                let v = &eb[(n * nf + i) * nr..(n * nf + i + 1) * nr];
                for (gv, e) in gn.iter_mut().zip(v) {
                    *gv += hv * e;
                }
            }
        }
        // ‖y − F ĥ‖² = ‖y‖² − Re(ĥᴴ Fᴴ y) at the least-squares ĥ
        let explained: f64 = (0..nf).map(|i| (h[i].conj() * fy[(i, 0)]).re).sum();
        let mut pt = Point {
            h,
            cost: (self.ynorm - explained).max(0.0),
            sin,
            d_distance: los.d_distance,
            d_cos: los.d_cos,
            dop,
            ah,
            u,
            u2,
            eb,
            g,
            zy,
            chol,
        };
        if pt.cost < EXPLICIT_BELOW * self.ynorm {
            pt.cost = self.residual(&pt).iter().map(|z| z.norm_sqr()).sum();
        }
        if !pt.cost.is_finite() {
            return None;
        }
        Some(pt)
    }

    /// The variable-projection normal equations at `pt`: A = Re(J_⊥ᴴ J_⊥), b = Re(J_⊥ᴴ r)
    /// with J_⊥ = (I − F (FᴴF)⁻¹ Fᴴ) J, J = ∂(F(p) ĥ)/∂p, in the order of p.
    pub fn normal_equations(&self, pt: &Point) -> (Mat<f64>, Mat<f64>) {
        let cfg = self.cfg;
        let k = pt.h.len() - 1;
        let (ns, nm, nt, nr, nf) = (cfg.n_sub, cfg.n_sym, cfg.n_tx, cfg.n_rx, k + 1);
        let np = 3 + 2 * k;
        // the three U factors: u, ∂u/∂cos φ, j ω_m u
        let mut uu = [
            vec![ZERO; ns * nm],
            vec![ZERO; ns * nm],
            vec![ZERO; ns * nm],
        ];
        let coef: Vec<c64> = (0..ns * nt)
            .map(|i| pt.ah[i] * (J * (self.kap[i / nt] * (i % nt) as f64)))
            .collect();
        let mut up = Split::zeros(ns * nm);
        kernels::weighted_rows(&mut up, &coef, false, &self.xt, nt);
        uu[1] = up.to_complex();
        for n in 0..ns {
            for m in 0..nm {
                let u = pt.u[n * nm + m];
                uu[0][n * nm + m] = u;
                uu[2][n * nm + m] = u * (J * self.ddop[m]);
            }
        }
        // W[n][a][b] = Σ_m conj(U_a) U_b
        let mut w = vec![ZERO; ns * 9];
        for n in 0..ns {
            for a in 0..3 {
                for b in a..3 {
                    let mut s = ZERO;
                    for m in 0..nm {
                        s += uu[a][n * nm + m].conj() * uu[b][n * nm + m];
                    }
                    w[n * 9 + a * 3 + b] = s;
                    w[n * 9 + b * 3 + a] = s.conj();
                }
            }
        }
        // demodulated residuals Z_a(r) = Z_a(y) − W[a][0] G
        let mut zr = [
            pt.zy.clone(),
            self.demodulate(&pt.dop, &uu[1]),
            self.demodulate(&pt.dop, &uu[2]),
        ];
        for (a, z) in zr.iter_mut().enumerate() {
            for n in 0..ns {
                let wa0 = w[n * 9 + a * 3];
                for r in 0..nr {
                    z[n * nr + r] -= wa0 * pt.g[n * nr + r];
                }
            }
        }
        // The terms D U_a V: F_0..F_K, then ∂/∂d, ∂/∂cos φ (two terms), ∂/∂v, ∂/∂θ_i, ∂/∂L_i.
        // All but the two G terms have U = u and V = α(n) · (E_k B_k or r E_k B_k), so their
        // inner products over r come from the moments Σ_r r^q conj(E_k B_k) E_l B_l, q = 0, 1, 2.
        let nterm = 3 * k + 5;
        let mut ua = vec![0usize; nterm];
        ua[k + 3] = 1;
        ua[k + 4] = 2;
        // basis index of each u-term: path k for E_k B_k, nf + k for r E_k B_k
        let mut basis = vec![usize::MAX; nterm];
        for i in 0..nf {
            basis[i] = i;
        }
        basis[k + 1] = 0;
        basis[k + 2] = nf;
        for i in 1..=k {
            basis[k + 4 + i] = nf + i;
            basis[2 * k + 4 + i] = i;
        }
        let nb = 2 * nf;
        let mut gam = vec![ZERO; nterm * nterm];
        let mut beta = vec![ZERO; nterm];
        let mut bg = vec![ZERO; nb * nb];
        let mut bgv = vec![ZERO; nb];
        let mut bz = vec![ZERO; nb];
        let mut alpha = vec![ZERO; nterm];
        for n in 0..ns {
            let (f, kap) = (self.freq[n], self.kap[n]);
            let eb = &pt.eb[n * nf * nr..(n + 1) * nf * nr];
            let z0 = &zr[0][n * nr..(n + 1) * nr];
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
            for b in 0..nb {
                bgv[b] = (0..nf).map(|l| bg[b * nb + l] * pt.h[l]).sum();
            }
            let gg: f64 = (0..nf).map(|i| (pt.h[i].conj() * bgv[i]).re).sum();
            // the scalar factors α(n)
            for i in 0..nf {
                alpha[i] = c64::new(1.0, 0.0);
            }
            alpha[k + 1] = pt.h[0] * (-J * (4.0 * PI * f / cfg.c));
            alpha[k + 2] = pt.h[0] * (-J * kap);
            for i in 1..=k {
                alpha[k + 4 + i] = pt.h[i] * (J * (kap * pt.sin[i]));
                alpha[2 * k + 4 + i] = pt.h[i] * (-J * (2.0 * PI * f / cfg.c));
            }
            let wn = &w[n * 9..(n + 1) * 9];
            let zg = |a: usize| -> c64 {
                let (gn, za) = (&pt.g[n * nr..(n + 1) * nr], &zr[a][n * nr..(n + 1) * nr]);
                gn.iter().zip(za).map(|(g, z)| g.conj() * z).sum()
            };
            for s in 0..nterm {
                for t in s..nterm {
                    let v = match (basis[s], basis[t]) {
                        (usize::MAX, usize::MAX) => wn[ua[s] * 3 + ua[t]] * gg,
                        (bs, usize::MAX) => wn[ua[t]] * (alpha[s].conj() * bgv[bs]),
                        (usize::MAX, bt) => wn[ua[s] * 3] * (alpha[t] * bgv[bt].conj()),
                        (bs, bt) => wn[0] * (alpha[s].conj() * alpha[t] * bg[bs * nb + bt]),
                    };
                    gam[s * nterm + t] += v;
                }
                beta[s] += match basis[s] {
                    usize::MAX => zg(ua[s]),
                    b => alpha[s].conj() * bz[b],
                };
            }
        }
        for s in 0..nterm {
            for t in 0..s {
                gam[s * nterm + t] = gam[t * nterm + s].conj();
            }
        }
        // columns as real combinations of terms: F_i, then p = (x, y, v, θ, L)
        let ncol = nf + np;
        let mut coef = vec![0.0; nterm * ncol];
        for i in 0..nf {
            coef[i * ncol + i] = 1.0;
        }
        for (c, dd, dc) in [
            (nf, pt.d_distance.x, pt.d_cos.x),
            (nf + 1, pt.d_distance.y, pt.d_cos.y),
        ] {
            coef[(k + 1) * ncol + c] = dd;
            coef[(k + 2) * ncol + c] = dc;
            coef[(k + 3) * ncol + c] = dc;
        }
        coef[(k + 4) * ncol + nf + 2] = 1.0;
        for i in 1..=k {
            coef[(k + 4 + i) * ncol + nf + 2 + i] = 1.0;
            coef[(2 * k + 4 + i) * ncol + nf + 2 + k + i] = 1.0;
        }
        let col_terms: Vec<Vec<(usize, f64)>> = (0..ncol)
            .map(|c| {
                (0..nterm)
                    .filter(|&s| coef[s * ncol + c] != 0.0)
                    .map(|s| (s, coef[s * ncol + c]))
                    .collect()
            })
            .collect();
        // the Gram matrix of the columns (F | J) and their inner products with r
        let mut gc = vec![ZERO; ncol * ncol];
        for a in 0..ncol {
            for b in a..ncol {
                let mut s = ZERO;
                for &(i, ci) in &col_terms[a] {
                    for &(j, cj) in &col_terms[b] {
                        s += gam[i * nterm + j] * (ci * cj);
                    }
                }
                gc[a * ncol + b] = s;
                gc[b * ncol + a] = s.conj();
            }
        }
        let inner: Vec<c64> = (0..ncol)
            .map(|a| col_terms[a].iter().map(|&(i, ci)| beta[i] * ci).sum())
            .collect();
        // X = (FᴴF)⁻¹ [FᴴJ | Fᴴr], with the Cholesky factor of the point
        let mut rhs = Mat::<c64>::from_fn(nf, np + 1, |i, j| {
            if j < np {
                gc[i * ncol + nf + j]
            } else {
                inner[i]
            }
        });
        let l = pt.chol.as_ref();
        l.solve_lower_triangular_in_place(rhs.as_mut());
        l.adjoint().solve_upper_triangular_in_place(rhs.as_mut());
        // A = Re(JᴴJ − (FᴴJ)ᴴ X), symmetric; b = Re(Jᴴr − (FᴴJ)ᴴ X_r)
        let mut a = Mat::<f64>::zeros(np, np);
        for i in 0..np {
            for j in i..np {
                let mut s = gc[(nf + i) * ncol + nf + j];
                for l in 0..nf {
                    s -= gc[l * ncol + nf + i].conj() * rhs[(l, j)];
                }
                a[(i, j)] = s.re;
            }
        }
        for i in 0..np {
            for j in 0..i {
                a[(i, j)] = a[(j, i)];
            }
        }
        let b = Mat::<f64>::from_fn(np, 1, |i, _| {
            let mut s = inner[nf + i];
            for l in 0..nf {
                s -= gc[l * ncol + nf + i].conj() * rhs[(l, np)];
            }
            s.re
        });
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::tests::{paper_cfg, test_state, test_x};
    use crate::echo::{self};
    use crate::locate::als_gn;

    fn noisy(y: &[c64], scale: f64, seed: u64) -> Vec<c64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        y.iter()
            .map(|v| v + c64::new(next(), next()) * scale)
            .collect()
    }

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

    #[test]
    fn matches_the_dense_least_squares_and_normal_equations() {
        for (nt, nr) in [(8, 8), (4, 4), (3, 5)] {
            let cfg = paper_cfg(nt, nr);
            for seed in 0..4u64 {
                let x = test_x(&cfg, seed);
                let (mut p, h) = test_state();
                p[0] += 0.3 * seed as f64;
                p[2] -= 0.7 * seed as f64;
                let y = noisy(&echo::echo(&cfg, &x, &p, &h).unwrap(), 3e-4, seed);
                // evaluate off the truth, so the residual and the gradient are not small
                let mut q = p.clone();
                q[0] += 0.21;
                q[1] -= 0.13;
                q[2] += 0.8;
                q[3] -= 0.01;
                q[6] += 0.4;
                let (ls, a0, b0) = dense(&cfg, &x, &y, &q);
                let fr = Frame::new(&cfg, &x, &y);
                let pt = fr.point(&q).unwrap();
                let hs = ls.h[0].norm();
                for i in 0..3 {
                    assert!((pt.h[i] - ls.h[i]).norm() <= 1e-11 * hs, "h[{i}]");
                }
                assert!((pt.cost - ls.cost).abs() <= 1e-11 * ls.cost);
                for (a, b) in fr.residual(&pt).iter().zip(&ls.resid) {
                    assert!((a - b).norm() <= 1e-11 * hs);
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
                            want[n * cfg.n_rx + r] +=
                                c * ls.resid[(n * cfg.n_sym + m) * cfg.n_rx + r];
                        }
                    }
                }
                let scale = want.iter().map(|z| z.norm()).fold(0.0, f64::max);
                for (a, b) in dz.iter().zip(&want) {
                    assert!((a - b).norm() <= 1e-9 * scale);
                }
                let (a, b) = fr.normal_equations(&pt);
                let np = q.len();
                for i in 0..np {
                    let bs = (a0[(i, i)] * ls.cost).sqrt();
                    assert!(
                        (b[(i, 0)] - b0[(i, 0)]).abs() <= 1e-8 * bs,
                        "b[{i}] {} vs {}",
                        b[(i, 0)],
                        b0[(i, 0)]
                    );
                    for j in 0..np {
                        let scale = (a0[(i, i)] * a0[(j, j)]).sqrt();
                        assert!(
                            (a[(i, j)] - a0[(i, j)]).abs() <= 1e-10 * scale,
                            "A[{i},{j}] {} vs {} ({nt}+{nr}, seed {seed})",
                            a[(i, j)],
                            a0[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn merged_paths_are_rank_deficient() {
        let cfg = paper_cfg(4, 4);
        let x = test_x(&cfg, 2);
        let (p, h) = test_state();
        let y = echo::echo(&cfg, &x, &p, &h).unwrap();
        let fr = Frame::new(&cfg, &x, &y);
        assert!(fr.point(&p).is_some());
        let mut pd = p.clone();
        pd[4] = pd[3];
        pd[6] = pd[5];
        assert!(fr.point(&pd).is_none());
    }
}

//! The sensing echo model and its kernel F(U, ρ) (docs/model.md §§3–4, paper eqs. (8), (17)–(22)).
//!
//! One frame is `N_c` subcarriers × `M` OFDM symbols × `N_R` receive antennas, flattened
//! row-major in that order (`row = (n·M + m)·N_R + r`), the same layout as the NumPy arrays
//! `(N_c, M, N_R)`. The transmit vectors `x` are `(N_c, M, N_T)`, row-major.
//!
//! The state vector is `p = (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K)` with `L_k = c·τ_k` the
//! IDR path length in metres. Column `k` of `F(p)` holds, over `(n, m, r)`,
//!
//! `F_k[n,m,r] = e^{−j2π f_n τ_k} · e^{+j2π f_d m T_sym} · b_n(θ_k)[r] · a_n^H(φ) x_{n,m}`
//!
//! with `τ_0 = 2‖Q_UE − Q_BS‖/c`, `θ_0 = φ(Q_UE)` and `f_d = 2 v f_c / c` (D1: the slow-time
//! Doppler progression). The echo is `y = F(p) h + n`, `h_k = α_k e^{j2π f_d τ_k}`.
use crate::c64;
use crate::cancel::Cancel;
use crate::error::{check_finite, check_positive, CoreError};
use crate::geometry::ArrayFrame;
use crate::steering::{conj_steering_into, steering_into, wavenumber};
use faer::Mat;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Everything about one sensing frame that is not an unknown.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameConfig {
    /// Carrier f_c in Hz.
    pub carrier_hz: f64,
    /// Subcarrier spacing Δf in Hz; subcarrier n (1-based) sits at f_n = n Δf (eq. 2).
    pub subcarrier_spacing_hz: f64,
    /// N_c, sensing subcarriers in the frame.
    pub n_sub: usize,
    /// M, OFDM symbols in the frame.
    pub n_sym: usize,
    /// N_T, transmit elements.
    pub n_tx: usize,
    /// N_R, receive elements.
    pub n_rx: usize,
    /// T_sym, OFDM symbol time in s (slow-time Doppler step).
    pub symbol_time_s: f64,
    /// d_A, element spacing in m.
    pub spacing_m: f64,
    /// Speed of light in m/s.
    pub c: f64,
    /// Position and axis of the BS array.
    pub frame: ArrayFrame,
}

impl FrameConfig {
    /// Checks every field; the error names the field.
    pub fn validate(&self) -> Result<(), CoreError> {
        check_positive("carrier_hz", self.carrier_hz)?;
        check_positive("subcarrier_spacing_hz", self.subcarrier_spacing_hz)?;
        check_positive("symbol_time_s", self.symbol_time_s)?;
        check_positive("spacing_m", self.spacing_m)?;
        check_positive("c", self.c)?;
        for (name, v) in [
            ("n_sub", self.n_sub),
            ("n_sym", self.n_sym),
            ("n_tx", self.n_tx),
            ("n_rx", self.n_rx),
        ] {
            if v == 0 {
                return Err(CoreError::invalid(name, "must be >= 1, got 0"));
            }
        }
        check_finite("origin", self.frame.origin.as_slice())?;
        check_finite("axis", self.frame.axis.as_slice())?;
        Ok(())
    }

    /// Rows of F: N_c · M · N_R.
    pub fn rows(&self) -> usize {
        self.n_sub * self.n_sym * self.n_rx
    }

    /// Length of the flattened transmit block: N_c · M · N_T.
    pub fn x_len(&self) -> usize {
        self.n_sub * self.n_sym * self.n_tx
    }

    /// Baseband frequency f_n of the 0-based subcarrier index `n` (eq. 2: f = (n+1) Δf).
    #[inline]
    pub fn freq(&self, n: usize) -> f64 {
        (n + 1) as f64 * self.subcarrier_spacing_hz
    }

    /// κ_n = 2π (f_c + f_n) d_A / c, the steering phase per element and unit cos φ of
    /// subcarrier n (eqs. 3–4, docs/model.md §2).
    pub fn kappa(&self, n: usize) -> f64 {
        wavenumber(self.carrier_hz + self.freq(n), self.spacing_m, self.c)
    }

    /// Doppler shift of radial speed `v` (m/s): f_d = 2 v f_c / c.
    #[inline]
    pub fn doppler(&self, v: f64) -> f64 {
        2.0 * v * self.carrier_hz / self.c
    }

    /// Checks the length of a transmit block `x` (N_c, M, N_T).
    pub fn check_x_shape(&self, x: &[c64]) -> Result<(), CoreError> {
        self.check_block_len("x", x.len(), self.n_tx)
    }

    /// Checks the length of an echo `y` (N_c, M, N_R).
    pub fn check_y_shape(&self, y: &[c64]) -> Result<(), CoreError> {
        self.check_block_len("y", y.len(), self.n_rx)
    }

    /// Checks that the array `name` of `len` elements is one frame block (N_c, M, `last`).
    fn check_block_len(
        &self,
        name: &'static str,
        len: usize,
        last: usize,
    ) -> Result<(), CoreError> {
        if len != self.n_sub * self.n_sym * last {
            return Err(CoreError::shape(
                name,
                format!("({}, {}, {})", self.n_sub, self.n_sym, last),
                format!("{len} elements"),
            ));
        }
        Ok(())
    }

    /// Checks a transmit block `x` (N_c, M, N_T) and a frame `y` (N_c, M, N_R): shapes and
    /// finite values.
    pub fn check_frame(&self, x: &[c64], y: &[c64]) -> Result<(), CoreError> {
        self.check_x_shape(x)?;
        self.check_y_shape(y)?;
        check_finite_complex("x", x)?;
        check_finite_complex("y", y)
    }

    /// Checks a transmit block and a state vector, returning K.
    pub fn check_inputs(&self, x: &[c64], p: &[f64]) -> Result<usize, CoreError> {
        self.check_x_shape(x)?;
        if x.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
            return Err(CoreError::invalid("x", "contains NaN or inf"));
        }
        let k = n_paths(p)?;
        if cfg_distance(self, p) <= 0.0 {
            return Err(CoreError::invalid(
                "p",
                "the UE position coincides with the array (direction undefined)",
            ));
        }
        Ok(k)
    }
}

fn cfg_distance(cfg: &FrameConfig, p: &[f64]) -> f64 {
    (Vector2::new(p[0], p[1]) - cfg.frame.origin).norm()
}

/// Checks that a complex vector is finite.
pub fn check_finite_complex(name: &'static str, v: &[c64]) -> Result<(), CoreError> {
    match v
        .iter()
        .position(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        None => Ok(()),
        Some(i) => Err(CoreError::invalid(
            name,
            format!("non-finite value at index {i}"),
        )),
    }
}

/// Number of IDR paths K of a state vector of length 3 + 2K.
pub fn n_paths(p: &[f64]) -> Result<usize, CoreError> {
    if p.len() < 3 || (p.len() - 3) % 2 != 0 {
        return Err(CoreError::shape(
            "p",
            "(3 + 2K,)",
            format!("({},)", p.len()),
        ));
    }
    check_finite("p", p)?;
    Ok((p.len() - 3) / 2)
}

/// Per-path quantities of a state vector.
struct Paths {
    cos: Vec<f64>,
    sin: Vec<f64>,
    tau: Vec<f64>,
    los: crate::geometry::LineOfSight,
    fd: f64,
}

fn paths(cfg: &FrameConfig, p: &[f64], k: usize) -> Paths {
    let los = cfg.frame.line_of_sight(Vector2::new(p[0], p[1]));
    let mut cos = Vec::with_capacity(k + 1);
    let mut sin = Vec::with_capacity(k + 1);
    let mut tau = Vec::with_capacity(k + 1);
    cos.push(los.cos);
    sin.push((1.0 - los.cos * los.cos).max(0.0).sqrt());
    tau.push(2.0 * los.distance / cfg.c);
    for i in 1..=k {
        cos.push(p[2 + i].cos());
        sin.push(p[2 + i].sin());
        tau.push(p[2 + k + i] / cfg.c);
    }
    Paths {
        cos,
        sin,
        tau,
        los,
        fd: cfg.doppler(p[2]),
    }
}

/// Fills `f` (rows × (K+1)) with F(p) and, when given, `jac` (rows × (3+2K)) with
/// J = ∂(F(p) h)/∂p, analytic (Appendix A, corrected and extended to v and ρ).
fn fill(
    cfg: &FrameConfig,
    x: &[c64],
    p: &[f64],
    k: usize,
    h: Option<&[c64]>,
    f: &mut [c64],
    mut jac: Option<&mut [c64]>,
) {
    // f: rows × (K+1) and jac: rows × (3+2K), both row-major (contiguous writes)
    let (nf, nj) = (k + 1, 3 + 2 * k);
    let pp = paths(cfg, p, k);
    let (nsym, nt, nr) = (cfg.n_sym, cfg.n_tx, cfg.n_rx);
    let j = c64::new(0.0, 1.0);
    let dop: Vec<c64> = (0..nsym)
        .map(|m| c64::cis(2.0 * PI * pp.fd * m as f64 * cfg.symbol_time_s))
        .collect();
    // ∂(phase of D[m])/∂v = 2π (2 f_c / c) m T_sym
    let ddop: Vec<f64> = (0..nsym)
        .map(|m| 2.0 * PI * 2.0 * cfg.carrier_hz / cfg.c * m as f64 * cfg.symbol_time_s)
        .collect();
    let mut b = vec![c64::new(0.0, 0.0); (k + 1) * nr];
    let mut e = vec![c64::new(0.0, 0.0); k + 1];
    let mut tk = vec![c64::new(0.0, 0.0); k + 1];
    let mut ah = vec![c64::new(0.0, 0.0); nt];
    for n in 0..cfg.n_sub {
        let fnb = cfg.freq(n);
        let kap = cfg.kappa(n);
        for i in 0..=k {
            e[i] = c64::cis(-2.0 * PI * fnb * pp.tau[i]);
            steering_into(kap, pp.cos[i], &mut b[i * nr..(i + 1) * nr]);
        }
        // conj(a_n(φ))[t], once per subcarrier
        conj_steering_into(kap, pp.cos[0], &mut ah);
        for m in 0..nsym {
            // u = a_n^H(φ) x_{n,m} and u' = ∂u/∂cos φ
            let xs = &x[(n * nsym + m) * nt..(n * nsym + m + 1) * nt];
            let mut u = c64::new(0.0, 0.0);
            let mut up = c64::new(0.0, 0.0);
            for (t, (xv, av)) in xs.iter().zip(&ah).enumerate() {
                let a = av * xv;
                u += a;
                up += a * (j * (kap * t as f64));
            }
            for r in 0..nr {
                let row = (n * nsym + m) * nr + r;
                for i in 0..=k {
                    tk[i] = e[i] * dop[m] * b[i * nr + r];
                    f[row * nf + i] = tk[i] * u;
                }
                if let (Some(jm), Some(h)) = (jac.as_deref_mut(), h) {
                    let mut sum_s = c64::new(0.0, 0.0);
                    let mut sum_up = c64::new(0.0, 0.0);
                    for i in 0..=k {
                        let t = tk[i] * h[i];
                        sum_s += t * u;
                        sum_up += t * up;
                        if i >= 1 {
                            let s = t * u;
                            jm[row * nj + 2 + i] = s * (j * (kap * r as f64 * pp.sin[i]));
                            jm[row * nj + 2 + k + i] = s * (-j * (2.0 * PI * fnb / cfg.c));
                        }
                    }
                    let s0 = tk[0] * h[0] * u;
                    // ∂/∂d through τ_0 = 2d/c, ∂/∂cos φ through b_n(θ_0) and a_n^H(φ)
                    let c_dist = s0 * (-j * (4.0 * PI * fnb / cfg.c));
                    let c_cos = s0 * (-j * (kap * r as f64)) + sum_up;
                    jm[row * nj] = c_dist * pp.los.d_distance.x + c_cos * pp.los.d_cos.x;
                    jm[row * nj + 1] = c_dist * pp.los.d_distance.y + c_cos * pp.los.d_cos.y;
                    jm[row * nj + 2] = sum_s * (j * ddop[m]);
                }
            }
        }
    }
}

/// The domain of F(p) (docs/model.md §4, *Domain of the kernel*): every phase of the model —
/// 2π f_n τ_k of each path at the highest subcarrier and the Doppler 2π f_d m T_sym at the last
/// symbol — must be a finite float, computed exactly as [`fill`] computes it (rounding is
/// monotone, so the extremes decide). Beyond it cis() of an infinite phase is NaN.
fn check_phases(cfg: &FrameConfig, p: &[f64], k: usize) -> Result<(), CoreError> {
    let f_top = cfg.freq(cfg.n_sub.max(1) - 1);
    let phase = |tau: f64| 2.0 * PI * f_top * tau;
    let d = cfg_distance(cfg, p);
    if !phase(2.0 * d / cfg.c).is_finite() {
        return Err(CoreError::invalid(
            "p",
            format!(
                "the UE at ({:e}, {:e}) m: its delay phase 2π f τ_0 is beyond the range of f64",
                p[0], p[1]
            ),
        ));
    }
    let last = cfg.n_sym.max(1) - 1;
    if !(2.0 * PI * cfg.doppler(p[2]) * last as f64 * cfg.symbol_time_s).is_finite() {
        return Err(CoreError::invalid(
            "p",
            format!(
                "the speed {:e} m/s: its Doppler phase is beyond the range of f64",
                p[2]
            ),
        ));
    }
    if let Some(l) = p[3 + k..].iter().find(|&&l| !phase(l / cfg.c).is_finite()) {
        return Err(CoreError::invalid(
            "p",
            format!("the IDR path length {l:e} m: its delay phase is beyond the range of f64"),
        ));
    }
    Ok(())
}

/// A non-finite entry of F or J from finite phases: the transmit vectors or the gains are too
/// large for the products (docs/model.md §4, *Domain of the kernel*).
fn check_output(x: &[c64], h: &[c64], out: &[c64]) -> Result<(), CoreError> {
    if out.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
        return Ok(());
    }
    let big = |v: &[c64]| v.iter().any(|z| z.norm_sqr() > f64::MAX.sqrt());
    let culprit = if big(x) {
        "x"
    } else if big(h) {
        "h"
    } else {
        "p"
    };
    Err(CoreError::invalid(
        culprit,
        "the columns F(p) (or their Jacobian) overflow at these values: beyond the range of f64",
    ))
}

/// F(p): the (N_c M N_R) × (K+1) column matrix of docs/model.md §4.
pub fn columns(cfg: &FrameConfig, x: &[c64], p: &[f64]) -> Result<Mat<c64>, CoreError> {
    let k = cfg.check_inputs(x, p)?;
    check_phases(cfg, p, k)?;
    let rows = cfg.rows();
    let mut f = vec![c64::new(0.0, 0.0); rows * (k + 1)];
    fill(cfg, x, p, k, None, &mut f, None);
    check_output(x, &[], &f)?;
    Ok(Mat::from_fn(rows, k + 1, |i, c| f[i * (k + 1) + c]))
}

/// F(p) and the Jacobian J = ∂(F(p) h)/∂p, (N_c M N_R) × (3 + 2K), columns ordered as p.
pub fn columns_and_jacobian(
    cfg: &FrameConfig,
    x: &[c64],
    p: &[f64],
    h: &[c64],
) -> Result<(Mat<c64>, Mat<c64>), CoreError> {
    let k = cfg.check_inputs(x, p)?;
    CoreError::check_len("h", h.len(), k + 1)?;
    check_finite_complex("h", h)?;
    check_phases(cfg, p, k)?;
    let rows = cfg.rows();
    let (nf, nj) = (k + 1, 3 + 2 * k);
    let mut f = vec![c64::new(0.0, 0.0); rows * nf];
    let mut jac = vec![c64::new(0.0, 0.0); rows * nj];
    fill(cfg, x, p, k, Some(h), &mut f, Some(&mut jac));
    check_output(x, h, &f)?;
    check_output(x, h, &jac)?;
    Ok((
        Mat::from_fn(rows, nf, |i, c| f[i * nf + c]),
        Mat::from_fn(rows, nj, |i, c| jac[i * nj + c]),
    ))
}

/// The noise-free echo y = F(p) h, flattened (N_c, M, N_R).
pub fn echo(cfg: &FrameConfig, x: &[c64], p: &[f64], h: &[c64]) -> Result<Vec<c64>, CoreError> {
    let f = columns(cfg, x, p)?;
    CoreError::check_len("h", h.len(), f.ncols())?;
    check_finite_complex("h", h)?;
    let mut y = vec![c64::new(0.0, 0.0); cfg.rows()];
    for (i, yv) in y.iter_mut().enumerate() {
        let mut s = c64::new(0.0, 0.0);
        for (kk, hv) in h.iter().enumerate() {
            s += f[(i, kk)] * hv;
        }
        *yv = s;
    }
    check_output(x, h, &y)?;
    Ok(y)
}

/// Noise-free echoes of a batch of T frames, in parallel: `xs` is T·x_len, `ps` is T·(3+2K),
/// `hs` is T·(K+1); the result is T·rows. Stops with [`CoreError::Interrupted`] once `cancel`
/// is set.
pub fn echo_batch(
    cfg: &FrameConfig,
    xs: &[c64],
    ps: &[f64],
    hs: &[c64],
    t: usize,
    cancel: &Cancel,
) -> Result<Vec<c64>, CoreError> {
    if t == 0 || ps.len() % t != 0 {
        return Err(CoreError::shape(
            "p",
            "(T, 3 + 2K)",
            format!("{} elements for T = {t}", ps.len()),
        ));
    }
    let np = ps.len() / t;
    let k = n_paths(&ps[..np])?;
    if xs.len() != t * cfg.x_len() {
        return Err(CoreError::shape(
            "x",
            format!("(T={t}, {}, {}, {})", cfg.n_sub, cfg.n_sym, cfg.n_tx),
            format!("{} elements", xs.len()),
        ));
    }
    if hs.len() != t * (k + 1) {
        return Err(CoreError::shape(
            "h",
            format!("(T={t}, {})", k + 1),
            format!("{} elements", hs.len()),
        ));
    }
    let rows = cfg.rows();
    let xl = cfg.x_len();
    let out: Result<Vec<Vec<c64>>, CoreError> = (0..t)
        .into_par_iter()
        .map(|i| {
            cancel.check()?;
            echo(
                cfg,
                &xs[i * xl..(i + 1) * xl],
                &ps[i * np..(i + 1) * np],
                &hs[i * (k + 1)..(i + 1) * (k + 1)],
            )
        })
        .collect();
    let mut y = Vec::with_capacity(t * rows);
    for v in out? {
        y.extend_from_slice(&v);
    }
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{paper_cfg, test_frame, test_state, test_x, TestFrame};

    #[test]
    fn states_beyond_the_domain_are_named_errors() {
        // docs/model.md §4, *Domain of the kernel*: a phase beyond f64 is a named error, never
        // NaN columns (long fuzz run, session 6: a state of 1e308 everywhere).
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 3);
        let (p, h) = test_state();
        let fin =
            |f: &Mat<c64>| (0..f.nrows()).all(|i| (0..f.ncols()).all(|c| f[(i, c)].is_finite()));
        assert!(fin(&columns(&cfg, &x, &p).unwrap()));
        let mut bad = Vec::new();
        bad.push(vec![1e308; p.len()]);
        for (i, v) in [(0, 1e200), (1, -1e300), (2, 1e306), (2, -1e300)] {
            let mut q = p.clone();
            q[i] = v;
            bad.push(q);
        }
        for q in &bad {
            let e = columns(&cfg, &x, q).expect_err(&format!("{q:?}"));
            assert_eq!(e.argument(), "p", "{q:?}: {e}");
            let e = columns_and_jacobian(&cfg, &x, q, &h).unwrap_err();
            assert_eq!(e.argument(), "p", "{q:?}: {e}");
            assert_eq!(echo(&cfg, &x, q, &h).unwrap_err().argument(), "p");
        }
        // An IDR length whose delay phase overflows (c = 1 m/s: 2π f τ = 4.9e7 L); with the
        // paper's c every finite length has a finite phase, however meaningless.
        let slow = FrameConfig {
            c: 1.0,
            ..cfg.clone()
        };
        let mut q = p.clone();
        q[6] = -1e302;
        assert_eq!(columns(&slow, &x, &q).unwrap_err().argument(), "p");
        q[6] = 1e200;
        assert!(fin(&columns(&slow, &x, &q).unwrap()));
        // Finite phases but huge transmit vectors or gains: the products overflow.
        // (Finite columns or an error naming x, and the largest scale overflows.)
        let mut errors = 0;
        for scale in [1e300, 1e306, 1e308] {
            let huge_x: Vec<c64> = x.iter().map(|z| z * scale).collect();
            match columns_and_jacobian(&cfg, &huge_x, &p, &h) {
                Ok((f, j)) => assert!(fin(&f) && fin(&j), "{scale:e}"),
                Err(e) => {
                    assert_eq!(e.argument(), "x", "{scale:e}: {e}");
                    errors += 1;
                }
            }
        }
        assert!(errors > 0);
        let huge_h = vec![c64::new(1e308, -1e308); h.len()];
        let e = columns_and_jacobian(&cfg, &x, &p, &huge_h).unwrap_err();
        assert_eq!(e.argument(), "h", "{e}");
        assert_eq!(echo(&cfg, &x, &p, &huge_h).unwrap_err().argument(), "h");
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let cfg = paper_cfg(8, 8);
        let x = test_x(&cfg, 3);
        let (p, h) = test_state();
        let (_, jac) = columns_and_jacobian(&cfg, &x, &p, &h).unwrap();
        for col in 0..p.len() {
            let step = if col < 3 {
                1e-5
            } else if col < 5 {
                1e-7
            } else {
                1e-5
            };
            let mut pp = p.clone();
            pp[col] += step;
            let yp = echo(&cfg, &x, &pp, &h).unwrap();
            pp[col] -= 2.0 * step;
            let ym = echo(&cfg, &x, &pp, &h).unwrap();
            let mut err = 0.0f64;
            let mut norm = 0.0f64;
            for row in 0..cfg.rows() {
                let fd = (yp[row] - ym[row]) / (2.0 * step);
                err = err.max((fd - jac[(row, col)]).norm());
                norm = norm.max(jac[(row, col)].norm());
            }
            assert!(err <= 1e-6 * norm, "column {col}: err {err}, norm {norm}");
        }
    }

    #[test]
    fn echo_is_f_times_h_and_batch_agrees() {
        let TestFrame { cfg, x, p, h, y } = test_frame(4, 9);
        let f = columns(&cfg, &x, &p).unwrap();
        assert_eq!(f.ncols(), 3);
        let mut xs = x.clone();
        xs.extend_from_slice(&x);
        let mut ps = p.clone();
        ps.extend_from_slice(&p);
        let mut hs = h.clone();
        hs.extend_from_slice(&h);
        let yb = echo_batch(&cfg, &xs, &ps, &hs, 2, &Cancel::new()).unwrap();
        assert_eq!(&yb[..y.len()], &y[..]);
        assert_eq!(&yb[y.len()..], &y[..]);
    }

    #[test]
    fn bad_inputs_name_the_argument() {
        let cfg = paper_cfg(4, 4);
        let x = test_x(&cfg, 1);
        assert_eq!(
            columns(&cfg, &x[1..], &[1.0, 2.0, 0.0])
                .unwrap_err()
                .argument(),
            "x"
        );
        assert_eq!(columns(&cfg, &x, &[1.0, 2.0]).unwrap_err().argument(), "p");
        assert_eq!(
            columns(&cfg, &x, &[1.0, f64::NAN, 0.0])
                .unwrap_err()
                .argument(),
            "p"
        );
        let mut bad = cfg.clone();
        bad.n_rx = 0;
        assert_eq!(bad.validate().unwrap_err().argument(), "n_rx");
    }
}

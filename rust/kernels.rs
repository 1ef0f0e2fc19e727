//! The innermost loops of the location search, written once and compiled twice: for the
//! baseline target and, on x86-64, with AVX2 enabled, picked at run time. Neither build uses
//! FMA and neither reorders a sum, so both give bitwise the same results; AVX2 only runs four
//! f64 lanes at a time where the baseline runs two.
use crate::c64;

/// Does this CPU run the AVX2 builds? (std caches the CPUID probe.)
#[inline]
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `pub fn $name(args)` that runs `$body` compiled for AVX2 when the CPU has it.
macro_rules! multiversion {
    ($(#[$doc:meta])* fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            unsafe fn body_avx2($($arg: $ty),*) {
                body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if avx2() {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                unsafe { body_avx2($($arg),*) };
                return;
            }
            body($($arg),*)
        }
    };
}

/// A complex array stored as split real and imaginary parts (the layout the kernels vectorise).
#[derive(Debug, Clone, Default)]
pub struct Split {
    pub re: Vec<f64>,
    pub im: Vec<f64>,
}

impl Split {
    pub fn from_complex(v: &[c64]) -> Self {
        Split {
            re: v.iter().map(|z| z.re).collect(),
            im: v.iter().map(|z| z.im).collect(),
        }
    }

    pub fn to_complex(&self) -> Vec<c64> {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(&a, &b)| c64::new(a, b))
            .collect()
    }

    pub fn len(&self) -> usize {
        self.re.len()
    }

    pub fn is_empty(&self) -> bool {
        self.re.is_empty()
    }
}

multiversion! {
    /// `out[i, :] = Σ_j c[i, j] · data[i, j, :]` for the rows i = coef.len() / inner, with
    /// c = coef (or conj(coef) when `conj`) and `data` of shape (rows, inner, len), row-major
    /// and split; the sum over j runs in order.
    fn weighted_rows(out: &mut Split, coef: &[c64], conj: bool, data: &Split, inner: usize) {
        let rows = coef.len() / inner;
        let len = out.len() / rows;
        out.re.fill(0.0);
        out.im.fill(0.0);
        for i in 0..rows {
            let or = &mut out.re[i * len..(i + 1) * len];
            let oi = &mut out.im[i * len..(i + 1) * len];
            for j in 0..inner {
                let c = coef[i * inner + j];
                let c = if conj { c.conj() } else { c };
                let o = (i * inner + j) * len;
                let (dr, di) = (&data.re[o..o + len], &data.im[o..o + len]);
                for k in 0..len {
                    or[k] += c.re * dr[k] - c.im * di[k];
                    oi[k] += c.re * di[k] + c.im * dr[k];
                }
            }
        }
    }
}

multiversion! {
    /// `acc[k] += Σ_i |y[i, k] − c[i] · g[i / inner, k]|²` for the rows i = 0..coef.len(), with
    /// `y` of shape (rows, len) and `g` of shape (rows / inner, len), split, len = acc.len(): the
    /// squared residual of a rank-one-per-row model, summed per column k in row order (the
    /// caller sums `acc` in order, so both builds give the same bits).
    fn residual_sq(acc: &mut [f64], y: &Split, coef: &[c64], g: &Split, inner: usize) {
        let len = acc.len();
        for (i, c) in coef.iter().enumerate() {
            let n = i / inner;
            let (yr, yi) = (&y.re[i * len..(i + 1) * len], &y.im[i * len..(i + 1) * len]);
            let (gr, gi) = (&g.re[n * len..(n + 1) * len], &g.im[n * len..(n + 1) * len]);
            for k in 0..len {
                let er = yr[k] - (c.re * gr[k] - c.im * gi[k]);
                let ei = yi[k] - (c.re * gi[k] + c.im * gr[k]);
                acc[k] += er * er + ei * ei;
            }
        }
    }
}

/// The (N_c, A, B) block `data` transposed to (N_c, B, A).
pub fn transpose_inner(data: &[c64], n: usize, a: usize, b: usize) -> Vec<c64> {
    let mut out = vec![c64::new(0.0, 0.0); data.len()];
    for i in 0..n {
        for j in 0..a {
            for k in 0..b {
                out[(i * b + k) * a + j] = data[(i * a + j) * b + k];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, seed: u64) -> Vec<c64> {
        let mut r = crate::testing::Lcg(seed);
        (0..n)
            .map(|_| {
                let a = r.uniform() - 0.5;
                c64::new(a, (r.0 % 1000) as f64 / 1000.0 - 0.5)
            })
            .collect()
    }

    #[test]
    fn kernels_match_plain_loops() {
        let (rows, inner, len) = (3, 5, 7);
        let coef = data(rows * inner, 1);
        let d = data(rows * inner * len, 2);
        let ds = Split::from_complex(&d);
        for conj in [false, true] {
            let mut out = Split::from_complex(&data(rows * len, 5));
            weighted_rows(&mut out, &coef, conj, &ds, inner);
            let out = out.to_complex();
            for i in 0..rows {
                for k in 0..len {
                    let mut s = c64::new(0.0, 0.0);
                    for j in 0..inner {
                        let c = coef[i * inner + j];
                        s += if conj { c.conj() } else { c } * d[(i * inner + j) * len + k];
                    }
                    assert_eq!(out[i * len + k], s);
                }
            }
        }
        // the residual kernel against a plain complex loop
        let g = data(rows * len, 7);
        let gs = Split::from_complex(&g);
        let y = data(rows * inner * len, 8);
        let ys = Split::from_complex(&y);
        let mut acc = vec![0.0; len];
        residual_sq(&mut acc, &ys, &coef, &gs, inner);
        for (k, a) in acc.iter().enumerate() {
            let mut want = 0.0;
            for i in 0..rows * inner {
                want += (y[i * len + k] - coef[i] * g[(i / inner) * len + k]).norm_sqr();
            }
            // the same operations in the same order (no FMA in either build): the same bits
            assert_eq!(*a, want, "column {k}");
        }
        let t = transpose_inner(&d, rows, inner, len);
        assert_eq!(t[(2 * len + 3) * inner + 4], d[(2 * inner + 4) * len + 3]);
    }
}

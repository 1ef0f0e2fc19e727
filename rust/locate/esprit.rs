//! 2-D TLS-ESPRIT on the smoothed covariance (see [`subspace`](super::subspace)).
//!
//! The signal subspace `E_s` (L × d) of the centred 2-D harmonics is shift invariant in both
//! dimensions: `J_2 E_s = J_1 E_s Ψ`, with `J_1, J_2` selecting the first / last `L_n − 1`
//! subcarriers (Ψ_α, eigenvalues `e^{−jα_k}`) or the first / last `L_r − 1` antennas (Ψ_β,
//! eigenvalues `e^{−jβ_k}`). Each Ψ is the total-least-squares solution `Ψ = −V_12 V_22^{−1}`
//! from the `d` least right-singular vectors of `[J_1 E_s, J_2 E_s]` (taken from the
//! eigenvectors of its Gram matrix). Pairing: one eigenvector basis `T` of the fixed real mix
//! `Ψ_α + ζ Ψ_β` (ζ = 0.754877666…) diagonalises both, and `α_k, β_k` are read from
//! `diag(T^{−1} Ψ T)`, so each α comes with its own β.
use super::subspace::{Baseline, Harmonic, Prepared};
use crate::c64;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// 2-D TLS-ESPRIT, the location baseline ([`Baseline::estimate`]): it smooths a single path too (on one path its rotation
/// estimate from the whole 80-element aperture was worse than from the smoothed sub-arrays:
/// median AoA error 1.33× vs 1.25× a plain full-array MUSIC, docs/model.md §4), and each
/// shifted selection must hold twice the paths.
pub const ESPRIT: Baseline = Baseline {
    core: esprit_core,
    smooth_one_path: true,
    max_paths: |ln, lr| ((ln - 1) * lr / 2).min(ln * (lr - 1) / 2),
};

/// Inverse of a small square matrix; None when singular or non-finite.
fn inverse(m: &Mat<c64>) -> Option<Mat<c64>> {
    let n = m.nrows();
    let inv = m.partial_piv_lu().solve(Mat::<c64>::identity(n, n));
    let finite = inv
        .col_iter()
        .all(|c| c.iter().all(|v| v.re.is_finite() && v.im.is_finite()));
    finite.then_some(inv)
}

/// TLS rotation operator of the row selections `rows1 → rows2` of `es`.
fn tls_rotation(es: &Mat<c64>, rows1: &[usize], rows2: &[usize]) -> Option<Mat<c64>> {
    let d = es.ncols();
    let c = Mat::<c64>::from_fn(rows1.len(), 2 * d, |r, k| {
        if k < d {
            es[(rows1[r], k)]
        } else {
            es[(rows2[r], k - d)]
        }
    });
    let g = c.adjoint() * &c;
    let evd = g.self_adjoint_eigen(Side::Lower).ok()?;
    let v = evd.U();
    // Nondecreasing eigenvalues: the first d columns span the TLS null space.
    let v12 = Mat::<c64>::from_fn(d, d, |i, k| v[(i, k)]);
    let v22 = Mat::<c64>::from_fn(d, d, |i, k| v[(d + i, k)]);
    let inv = inverse(&v22)?;
    Some(-(v12 * inv))
}

fn esprit_core(prep: &Prepared) -> Vec<Harmonic> {
    let (ln, lr, d) = (prep.ln, prep.lr, prep.d);
    let mut fa1 = Vec::new();
    let mut fb1 = Vec::new();
    for i in 0..ln {
        for l in 0..lr {
            if i + 1 < ln {
                fa1.push(i * lr + l);
            }
            if l + 1 < lr {
                fb1.push(i * lr + l);
            }
        }
    }
    let fa2: Vec<usize> = fa1.iter().map(|p| p + lr).collect();
    let fb2: Vec<usize> = fb1.iter().map(|p| p + 1).collect();
    let (Some(psi_a), Some(psi_b)) = (
        tls_rotation(&prep.es, &fa1, &fa2),
        tls_rotation(&prep.es, &fb1, &fb2),
    ) else {
        return Vec::new();
    };
    let zeta = c64::new(0.754_877_666_246_692_7, 0.0);
    let mix = Mat::<c64>::from_fn(d, d, |i, k| psi_a[(i, k)] + psi_b[(i, k)] * zeta);
    let Ok(evd) = mix.eigen() else {
        return Vec::new();
    };
    let t = Mat::<c64>::from_fn(d, d, |i, k| evd.U()[(i, k)]);
    let Some(tinv) = inverse(&t) else {
        return Vec::new();
    };
    let da = &tinv * &psi_a * &t;
    let db = &tinv * &psi_b * &t;
    (0..d)
        .map(|k| Harmonic {
            alpha: -da[(k, k)].arg(),
            beta: -db[(k, k)].arg(),
        })
        .collect()
}

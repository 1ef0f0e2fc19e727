//! 2-D MUSIC over (delay, angle) on the smoothed covariance (see [`subspace`](super::subspace)).
//!
//! Pseudo-spectrum `P(α, β) = 1 / ‖E_n^H s(α, β)‖² = 1 / (‖s‖² − ‖E_s^H s‖²)` with the centred 2-D
//! harmonic `s[i, l] = e^{−j(α i' + β l')}`, evaluated on a grid uniform in path length (over
//! `path_range_m`) × `cos θ ∈ [−1, 1]`, its local maxima refined by damped Newton steps on
//! `‖E_s^H s‖²` (analytic gradient and Hessian) — from each of the best `max(4(K+1), K+5)` grid
//! maxima and from a ring of four starts a third of a beamwidth around the `K + 1` best —
//! duplicates merged, maxima pinned at `cos θ = ±1` dropped, the `K + 1` highest kept.
use super::subspace::{Baseline, Harmonic, Prepared};
use crate::c64;
use std::f64::consts::PI;

/// 2-D MUSIC, the location baseline ([`Baseline::estimate`]): a single path gets the whole aperture (smoothing would widen
/// its beam), and the rank of the covariance is its only limit on the paths.
pub const MUSIC: Baseline = Baseline {
    core: music_core,
    smooth_one_path: false,
    max_paths: |_, _| usize::MAX,
};

/// `f = ‖E_s^H s‖²`, its gradient and Hessian in (α, β).
fn objective(prep: &Prepared, alpha: f64, beta: f64) -> (f64, [f64; 2], [f64; 3]) {
    let (ln, lr) = (prep.ln, prep.lr);
    let ci = (ln as f64 - 1.0) / 2.0;
    let cl = (lr as f64 - 1.0) / 2.0;
    let (mut f, mut ga, mut gb, mut haa, mut hab, mut hbb) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let j = c64::new(0.0, 1.0);
    for k in 0..prep.d {
        let (mut c, mut ca, mut cb, mut caa, mut cab, mut cbb) = (
            c64::new(0.0, 0.0),
            c64::new(0.0, 0.0),
            c64::new(0.0, 0.0),
            c64::new(0.0, 0.0),
            c64::new(0.0, 0.0),
            c64::new(0.0, 0.0),
        );
        for i in 0..ln {
            let ip = i as f64 - ci;
            for l in 0..lr {
                let lp = l as f64 - cl;
                let t = prep.es[(i * lr + l, k)].conj() * c64::cis(-(alpha * ip + beta * lp));
                c += t;
                ca += t * (-j * ip);
                cb += t * (-j * lp);
                caa -= t * (ip * ip);
                cab -= t * (ip * lp);
                cbb -= t * (lp * lp);
            }
        }
        f += c.norm_sqr();
        ga += 2.0 * (c.conj() * ca).re;
        gb += 2.0 * (c.conj() * cb).re;
        haa += 2.0 * (ca.norm_sqr() + (c.conj() * caa).re);
        hab += 2.0 * ((ca.conj() * cb).re + (c.conj() * cab).re);
        hbb += 2.0 * (cb.norm_sqr() + (c.conj() * cbb).re);
    }
    (f, [ga, gb], [haa, hab, hbb])
}

/// Damped Newton ascent on f from a grid point; `max_step` bounds each move (a grid cell),
/// `beta_max` keeps |β| ≤ κ_mid.
fn refine(
    prep: &Prepared,
    mut a: f64,
    mut b: f64,
    max_step: [f64; 2],
    beta_max: f64,
) -> (f64, f64, f64) {
    let (mut f, mut g, mut h) = objective(prep, a, b);
    for _ in 0..60 {
        let [haa, hab, hbb] = h;
        let det = haa * hbb - hab * hab;
        let mut step = if haa < 0.0 && det > 0.0 {
            [
                -(hbb * g[0] - hab * g[1]) / det,
                -(-hab * g[0] + haa * g[1]) / det,
            ]
        } else {
            // Not locally concave: a gradient step scaled by the Hessian's size.
            let s = haa.abs() + hbb.abs() + hab.abs() + 1e-300;
            [g[0] / s, g[1] / s]
        };
        for (st, m) in step.iter_mut().zip(max_step) {
            *st = st.clamp(-m, m);
        }
        if step[0].abs() < 1e-14 && step[1].abs() < 1e-14 {
            break;
        }
        let tol = 1e-13 * f.abs().max(1.0);
        let mut accepted = false;
        for _ in 0..40 {
            let (na, nb) = (a + step[0], (b + step[1]).clamp(-beta_max, beta_max));
            let (nf, ng, nh) = objective(prep, na, nb);
            if nf >= f - tol {
                accepted = (na - a).abs() + (nb - b).abs() > 0.0;
                a = na;
                b = nb;
                f = nf;
                g = ng;
                h = nh;
                break;
            }
            step = [step[0] * 0.5, step[1] * 0.5];
        }
        if !accepted {
            break;
        }
    }
    (a, b, f)
}

fn music_core(prep: &Prepared) -> Vec<Harmonic> {
    let (na, nb) = prep.grid;
    let map = prep.map;
    let wrap = map.full_period();
    let (l0, l1) = map.range;
    let lstep = if wrap {
        (l1 - l0) / na as f64
    } else {
        (l1 - l0) / (na - 1) as f64
    };
    let cstep = 2.0 / (nb - 1) as f64;
    let (ln, lr) = (prep.ln, prep.lr);
    let ci = (ln as f64 - 1.0) / 2.0;
    let cl = (lr as f64 - 1.0) / 2.0;
    // Grid in (α at cos = 0, β): separable, s = s_α ⊗ s_β. The small shear α(L, cos) − α(L, 0) is
    // left to the refinement.
    let betas: Vec<f64> = (0..nb)
        .map(|ib| map.beta(-1.0 + ib as f64 * cstep))
        .collect();
    let alphas: Vec<f64> = (0..na)
        .map(|ia| map.alpha(l0 + ia as f64 * lstep, 0.0))
        .collect();
    // t[ib][k][i] = Σ_l conj(E[i L_r + l, k]) e^{−jβ l'}
    let mut t = vec![c64::new(0.0, 0.0); nb * prep.d * ln];
    for (ib, &beta) in betas.iter().enumerate() {
        let sb: Vec<c64> = (0..lr).map(|l| c64::cis(-beta * (l as f64 - cl))).collect();
        for k in 0..prep.d {
            for i in 0..ln {
                t[(ib * prep.d + k) * ln + i] = (0..lr)
                    .map(|l| prep.es[(i * lr + l, k)].conj() * sb[l])
                    .sum();
            }
        }
    }
    let mut spec = vec![0.0; na * nb];
    let mut sa = vec![c64::new(0.0, 0.0); ln];
    for (ia, &alpha) in alphas.iter().enumerate() {
        for (i, s) in sa.iter_mut().enumerate() {
            *s = c64::cis(-alpha * (i as f64 - ci));
        }
        for ib in 0..nb {
            let mut f = 0.0;
            for k in 0..prep.d {
                let tk = &t[(ib * prep.d + k) * ln..(ib * prep.d + k + 1) * ln];
                let c: c64 = tk.iter().zip(&sa).map(|(a, b)| a * b).sum();
                f += c.norm_sqr();
            }
            spec[ia * nb + ib] = f;
        }
    }
    // Local maxima (8-neighbourhood; wrap in α over a full period).
    let mut peaks: Vec<(f64, usize, usize)> = Vec::new();
    for ia in 0..na {
        for ib in 0..nb {
            let v = spec[ia * nb + ib];
            let mut is_peak = true;
            'nb: for da in [-1i64, 0, 1] {
                for db in [-1i64, 0, 1] {
                    if da == 0 && db == 0 {
                        continue;
                    }
                    let ja = ia as i64 + da;
                    let ja = if wrap {
                        ja.rem_euclid(na as i64)
                    } else if ja < 0 || ja >= na as i64 {
                        continue;
                    } else {
                        ja
                    };
                    let jb = ib as i64 + db;
                    if jb < 0 || jb >= nb as i64 {
                        continue;
                    }
                    if spec[ja as usize * nb + jb as usize] > v {
                        is_peak = false;
                        break 'nb;
                    }
                }
            }
            if is_peak {
                peaks.push((v, ia, ib));
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let n_cand = (4 * prep.d).max(prep.d + 4);
    let max_step = [map.alpha_per_m * lstep, map.kappa_mid * cstep];
    let beta_max = map.kappa_mid;
    let mut found: Vec<(f64, f64, f64)> = Vec::new();
    // Starts: the best grid maxima, and around the d best of them a ring of four points a third
    // of a beamwidth away, so that two paths merged into one grid peak can still both be found.
    let mut starts: Vec<(f64, f64)> = Vec::new();
    for (rank, &(_, ia, ib)) in peaks.iter().take(n_cand).enumerate() {
        let (a, b) = (alphas[ia], betas[ib]);
        starts.push((a, b));
        if rank < prep.d {
            let (wa, wb) = (2.0 * PI / (3.0 * ln as f64), 2.0 * PI / (3.0 * lr as f64));
            for (da, db) in [(wa, 0.0), (-wa, 0.0), (0.0, wb), (0.0, -wb)] {
                starts.push((a + da, (b + db).clamp(-beta_max, beta_max)));
            }
        }
    }
    for (a0, b0) in starts {
        let (a, b, f) = refine(prep, a0, b0, max_step, beta_max);
        if !(a.is_finite() && b.is_finite() && f.is_finite()) {
            continue;
        }
        // A maximum pinned at cos θ = ±1 is an artefact of the grid edge, not a path.
        if b.abs() >= beta_max * (1.0 - 1e-9) {
            continue;
        }
        // Without a full period the refined peak must stay inside the range (give a grid cell).
        if !wrap {
            let raw = a / map.alpha_per_m - map.rbar_d * (b / map.kappa_mid).clamp(-1.0, 1.0);
            if raw < l0 - lstep || raw > l1 + lstep {
                continue;
            }
        }
        let dup = found.iter().any(|&(fa, fb, _)| {
            let mut da = (fa - a).abs() % (2.0 * PI);
            if wrap {
                da = da.min(2.0 * PI - da);
            }
            da < 1e-6 && (fb - b).abs() < 1e-6
        });
        if !dup {
            found.push((a, b, f));
        }
    }
    found.sort_by(|x, y| y.2.total_cmp(&x.2));
    found.truncate(prep.d);
    found
        .into_iter()
        .map(|(alpha, beta, _)| Harmonic { alpha, beta })
        .collect()
}

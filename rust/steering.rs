//! ULA steering vectors, eqs. (3)–(4) with the missing 1/c restored:
//! `a_n(φ)[t] = exp(−j 2π t f'_n d_A cos φ / c)`, t = 0..N−1, f'_n = f_c + f_n.
use crate::c64;

/// The phase slope of subcarrier frequency `f_prime` (Hz): κ = 2π f' d_A / c, rad per element
/// per unit cos φ.
#[inline]
pub fn wavenumber(f_prime: f64, spacing_m: f64, c: f64) -> f64 {
    2.0 * std::f64::consts::PI * f_prime * spacing_m / c
}

/// Element `t` of the steering vector, `exp(−j κ t cos φ)`; `t = 1` is the ratio of
/// consecutive elements.
#[inline]
pub fn element(kappa: f64, t: usize, cos: f64) -> c64 {
    c64::cis(-kappa * t as f64 * cos)
}

/// Element `t` of the conjugate steering vector, `exp(+j κ t cos φ)` (the rows of `a^H`).
#[inline]
pub fn conj_element(kappa: f64, t: usize, cos: f64) -> c64 {
    c64::cis(kappa * t as f64 * cos)
}

/// Writes the steering vector `exp(−j κ t cos φ)`, t = 0..out.len(), into `out`.
pub fn steering_into(kappa: f64, cos: f64, out: &mut [c64]) {
    for (t, o) in out.iter_mut().enumerate() {
        *o = element(kappa, t, cos);
    }
}

/// Writes the conjugate steering vector `exp(+j κ t cos φ)`, t = 0..out.len(), into `out`.
pub fn conj_steering_into(kappa: f64, cos: f64, out: &mut [c64]) {
    for (t, o) in out.iter_mut().enumerate() {
        *o = conj_element(kappa, t, cos);
    }
}

/// `start · stepᵗ`, t = 0, 1, …: a steering vector by recurrence (one complex product per
/// element instead of a `cis`; with `step = element(κ, 1, cos φ)` within a few ulps of
/// [`steering_into`] for the array sizes of docs/model.md §2), times a common phasor `start`.
pub fn powers(start: c64, step: c64) -> impl Iterator<Item = c64> {
    std::iter::successors(Some(start), move |a| Some(a * step))
}

/// The steering vector of `n` elements.
pub fn steering(n: usize, kappa: f64, cos: f64) -> Vec<c64> {
    let mut v = vec![c64::new(0.0, 0.0); n];
    steering_into(kappa, cos, &mut v);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_wavelength_broadside_and_endfire() {
        let fc = 60e9;
        let c = 3e8;
        let kappa = wavenumber(fc, c / (2.0 * fc), c);
        assert!((kappa - std::f64::consts::PI).abs() < 1e-12);
        let a = steering(4, kappa, 0.0);
        assert!(a.iter().all(|z| (z - c64::new(1.0, 0.0)).norm() < 1e-15));
        let a = steering(4, kappa, 1.0);
        assert!((a[1] - c64::new(-1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn the_forms_agree() {
        let (kappa, cos) = (3.1, 0.37);
        let a = steering(8, kappa, cos);
        let mut ah = vec![c64::new(0.0, 0.0); 8];
        conj_steering_into(kappa, cos, &mut ah);
        let by_step: Vec<c64> = powers(c64::new(1.0, 0.0), element(kappa, 1, cos))
            .take(8)
            .collect();
        for t in 0..8 {
            assert_eq!(ah[t], a[t].conj(), "t = {t}");
            assert!((by_step[t] - a[t]).norm() < 1e-14, "t = {t}");
        }
        assert_eq!(element(kappa, 1, cos), c64::cis(-kappa * cos));
        assert_eq!(conj_element(kappa, 1, cos), c64::cis(kappa * cos));
    }
}

//! ULA steering vectors, eqs. (3)–(4) with the missing 1/c restored:
//! `a_n(φ)[t] = exp(−j 2π t f'_n d_A cos φ / c)`, t = 0..N−1, f'_n = f_c + f_n.
use crate::c64;

/// The phase slope of subcarrier frequency `f_prime` (Hz): κ = 2π f' d_A / c, rad per element
/// per unit cos φ.
#[inline]
pub fn wavenumber(f_prime: f64, spacing_m: f64, c: f64) -> f64 {
    2.0 * std::f64::consts::PI * f_prime * spacing_m / c
}

/// Writes the steering vector `exp(−j κ t cos φ)`, t = 0..out.len(), into `out`.
pub fn steering_into(kappa: f64, cos: f64, out: &mut [c64]) {
    for (t, o) in out.iter_mut().enumerate() {
        *o = c64::cis(-kappa * t as f64 * cos);
    }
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
}

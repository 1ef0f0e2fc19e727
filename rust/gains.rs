//! The planner's link gains with the UE moved to many positions (docs/model.md §10.4,
//! `irslc.tracking.gains_at`): per position s and subcarrier n, SINR_com and SINR_rad per watt
//! with both beams at one direction θ_w. Only the UE's angle, range and DR gain follow the
//! position; the IDR echoes and the scattered downlink taps are those of the trial (§5, §10.4).
//!
//! The array factor A = Σ_t e^{jκ_n t (cos φ − cos θ_w)} / √N_T is summed as powers of one
//! unit phasor, term after term, as the NumPy version summed it; everything else is the
//! formula of §5 per element, in one pass without temporaries.
use crate::c64;
use crate::error::CoreError;

/// What the positions share: the subcarriers' quantities and the link constants.
pub struct Links<'a> {
    /// κ_n, the wavenumber times the element spacing (rad), length N.
    pub kappa: &'a [f64],
    /// N_T ≥ 1.
    pub n_tx: usize,
    /// N_R (the receive array's coherent gain on the DR).
    pub n_rx: f64,
    /// Σ_k |IDR echo_k,n|², the IDR power per subcarrier, length N.
    pub idr_power: &'a [f64],
    /// σ² of the sensing receiver (W).
    pub sense_noise: f64,
    /// The LoS part of the downlink, h_LoS,n^H w_n / (√β A_n) (the Rician LoS factor).
    pub los: c64,
    /// The scattered part Σ_t taps_n,t w_n,t, length N (zeros without scattering).
    pub scattered: &'a [c64],
    /// Noise plus interference of the UE receiver (W).
    pub com_noise: f64,
}

/// The moved UE of each position s: cos φ_s − cos θ_w, its range d_s (m) and its large-scale
/// gain β_s, all of length S.
pub struct Positions<'a> {
    pub dcos: &'a [f64],
    pub range: &'a [f64],
    pub beta: &'a [f64],
}

/// (SINR_com, SINR_rad) per W, row-major (S, N).
pub fn gains_at(l: &Links<'_>, q: &Positions<'_>) -> Result<(Vec<f64>, Vec<f64>), CoreError> {
    let n = l.kappa.len();
    let s = q.dcos.len();
    CoreError::check_len("idr_power", l.idr_power.len(), n)?;
    CoreError::check_len("scattered", l.scattered.len(), n)?;
    CoreError::check_len("range", q.range.len(), s)?;
    CoreError::check_len("beta", q.beta.len(), s)?;
    if l.n_tx == 0 {
        return Err(CoreError::invalid("n_tx", "must be at least 1"));
    }
    let norm = (l.n_tx as f64).sqrt();
    let mut sc = vec![0.0; s * n];
    let mut sr = vec![0.0; s * n];
    for i in 0..s {
        let alpha0 = 1.0 / (2.0 * q.range[i]).powi(2); // |α_0| of the moved DR
        let signal = alpha0 * alpha0 * l.n_rx;
        for k in 0..n {
            let (sin, cos) = (l.kappa[k] * q.dcos[i]).sin_cos();
            let step = c64::new(cos, sin);
            let mut acc = c64::new(0.0, 0.0);
            let mut term = c64::new(1.0, 0.0);
            for _ in 0..l.n_tx {
                acc += term;
                term *= step;
            }
            let a = acc / norm;
            let g_tx = a.norm_sqr();
            sr[i * n + k] = signal * g_tx / (l.idr_power[k] * g_tx + l.sense_noise);
            let hw = l.los * a + l.scattered[k];
            sc[i * n + k] = q.beta[i] * hw.norm_sqr() / l.com_noise;
        }
    }
    Ok((sc, sr))
}

/// Σ_n log2(1 + P_n g_n) as the log of a running product, its binary exponent taken out
/// whenever it grows past 2^512 (so that 128 factors of up to 2^200 cannot overflow): one
/// logarithm per sum instead of one per subcarrier. Each product rounds by at most an ulp, so
/// the sum is exact to about N · 2^-52 bits, far inside the planner's 1e-12 relative tolerance.
fn log2_sum(terms: impl Iterator<Item = f64>) -> f64 {
    const BIG: f64 = 1.340_780_792_994_259_7e154; // 2^512
    let mut prod = 1.0_f64;
    let mut exp = 0.0_f64;
    for t in terms {
        prod *= t;
        if prod > BIG {
            // prod = m · 2^e with m in [1, 2): keep m, count e (prod is finite and positive)
            let e = ((prod.to_bits() >> 52) & 0x7ff) as i64 - 1023;
            prod /= 2.0_f64.powi(e as i32);
            exp += e as f64;
        }
    }
    exp + prod.log2()
}

/// The rate Σ_{n: γ_n} log2(1 + P_n SINR_com,s,n) and the sensing mutual information
/// Σ_{n: not γ_n} log2(1 + P_n SINR_rad,s,n) of one plan (split γ, powers P, length N) on each of
/// S gain draws (row-major (S, N)), docs/model.md §10.4. A factor 1 + P g that is not finite
/// (or is below 1) makes its sum NaN, which no target meets.
pub fn plan_rates(
    gamma: &[bool],
    power: &[f64],
    sc: &[f64],
    sr: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), CoreError> {
    let n = gamma.len();
    CoreError::check_len("power", power.len(), n)?;
    if n == 0 {
        return Err(CoreError::invalid("gamma", "must not be empty"));
    }
    if sc.len() % n != 0 || sr.len() != sc.len() {
        return Err(CoreError::shape(
            "sinr_rad",
            format!("(S, {n}) like sinr_com"),
            format!("{} and {} values", sc.len(), sr.len()),
        ));
    }
    let s = sc.len() / n;
    let mut rate = Vec::with_capacity(s);
    let mut mi = Vec::with_capacity(s);
    let factor = |g: f64, p: f64| {
        let f = 1.0 + p * g;
        if f.is_finite() && f >= 1.0 {
            f
        } else {
            f64::NAN
        }
    };
    for i in 0..s {
        let (c, r) = (&sc[i * n..(i + 1) * n], &sr[i * n..(i + 1) * n]);
        rate.push(log2_sum(
            (0..n).filter(|&k| gamma[k]).map(|k| factor(c[k], power[k])),
        ));
        mi.push(log2_sum(
            (0..n)
                .filter(|&k| !gamma[k])
                .map(|k| factor(r[k], power[k])),
        ));
    }
    Ok((rate, mi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_of_products_is_the_sum_of_logs_even_past_overflow() {
        // 300 factors of 2^100 (a product of 2^30000, far past f64) and ordinary ones
        let big = vec![2.0_f64.powi(100); 300];
        assert_eq!(log2_sum(big.into_iter()), 30000.0);
        let mixed = [1.0, 3.5, 1e6, 1.0 + 1e-12, 7.25];
        let want: f64 = mixed.iter().map(|v: &f64| v.log2()).sum();
        assert!((log2_sum(mixed.into_iter()) - want).abs() < 1e-13 * want);
        assert_eq!(log2_sum(std::iter::empty()), 0.0);
    }

    #[test]
    fn plan_rates_sum_each_link_over_its_own_subcarriers() {
        let gamma = [true, false, true];
        let power = [1.0, 2.0, 0.0];
        // two draws
        let sc = [3.0, 100.0, 5.0, 7.0, 100.0, 1.0];
        let sr = [100.0, 1.5, 100.0, 100.0, 0.5, 100.0];
        let (rate, mi) = plan_rates(&gamma, &power, &sc, &sr).unwrap();
        assert!((rate[0] - 2.0).abs() < 1e-15 && (rate[1] - 3.0).abs() < 1e-15);
        assert!((mi[0] - 2.0).abs() < 1e-15 && (mi[1] - 1.0).abs() < 1e-15);
        let bad = plan_rates(&gamma, &[1.0, f64::INFINITY, 0.0], &sc, &sr).unwrap();
        assert!(bad.1[0].is_nan() && !bad.0[0].is_nan());
        assert_eq!(
            plan_rates(&gamma, &power, &sc, &sr[..5])
                .unwrap_err()
                .argument(),
            "sinr_rad"
        );
        assert_eq!(
            plan_rates(&gamma, &power[..2], &sc, &sr)
                .unwrap_err()
                .argument(),
            "power"
        );
    }

    fn links<'a>(kappa: &'a [f64], idr: &'a [f64], scat: &'a [c64]) -> Links<'a> {
        Links {
            kappa,
            n_tx: 4,
            n_rx: 8.0,
            idr_power: idr,
            sense_noise: 1e-12,
            los: c64::new(0.6, -0.3),
            scattered: scat,
            com_noise: 1e-11,
        }
    }

    #[test]
    fn the_array_factor_is_the_closed_form_dirichlet_kernel() {
        // |Σ_t e^{jxt}|² = sin²(N x / 2) / sin²(x / 2): an independent formula of the same sum
        let kappa = [1.0, 2.5, 4.0];
        let idr = [0.0; 3];
        let scat = [c64::new(0.0, 0.0); 3];
        let mut l = links(&kappa, &idr, &scat);
        l.sense_noise = 1.0;
        let q = Positions {
            dcos: &[0.3, -0.7],
            range: &[0.5, 0.5], // α_0 = 1, so SINR_rad = N_R g_tx
            beta: &[1.0, 1.0],
        };
        let (_, sr) = gains_at(&l, &q).unwrap();
        for (i, &dc) in q.dcos.iter().enumerate() {
            for (k, &kp) in kappa.iter().enumerate() {
                let x = kp * dc;
                let dirichlet = ((4.0 * x / 2.0).sin() / (x / 2.0).sin()).powi(2) / 4.0;
                let got = sr[i * 3 + k] / 8.0;
                assert!(
                    (got - dirichlet).abs() <= 1e-13 * dirichlet.max(1.0),
                    "{got} {dirichlet}"
                );
            }
        }
    }

    #[test]
    fn on_the_beam_the_gains_are_the_full_array_gains() {
        let kappa = [3.0, 5.0];
        let idr = [2.0, 0.5];
        let scat = [c64::new(0.1, 0.2), c64::new(-0.3, 0.0)];
        let l = links(&kappa, &idr, &scat);
        let q = Positions {
            dcos: &[0.0],
            range: &[10.0],
            beta: &[1e-6],
        };
        let (sc, sr) = gains_at(&l, &q).unwrap();
        let alpha0 = 1.0 / 400.0_f64;
        for k in 0..2 {
            // A = √N_T on the beam: g_tx = N_T
            let want_r = alpha0 * alpha0 * 8.0 * 4.0 / (idr[k] * 4.0 + 1e-12);
            assert!((sr[k] / want_r - 1.0).abs() < 1e-14);
            let hw = c64::new(0.6, -0.3) * 2.0 + scat[k];
            let want_c = 1e-6 * hw.norm_sqr() / 1e-11;
            assert!((sc[k] / want_c - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn lengths_that_disagree_are_named() {
        let kappa = [1.0, 2.0];
        let scat = [c64::new(0.0, 0.0); 2];
        let idr = [1.0];
        let q = Positions {
            dcos: &[0.1],
            range: &[5.0],
            beta: &[1.0],
        };
        let e = gains_at(&links(&kappa, &idr, &scat), &q).unwrap_err();
        assert_eq!(e.argument(), "idr_power");
        let idr = [1.0, 1.0];
        let q = Positions {
            dcos: &[0.1, 0.2],
            range: &[5.0],
            beta: &[1.0, 1.0],
        };
        assert_eq!(
            gains_at(&links(&kappa, &idr, &scat), &q)
                .unwrap_err()
                .argument(),
            "range"
        );
    }
}

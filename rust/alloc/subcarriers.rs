//! Subcarrier splits (paper Algorithm 2, eq. 42, and the random split of the RACA baselines) and
//! the joint allocation on a given split (Algorithm 3 on each subset).
use super::waterfill::{
    check_gains, check_p_max, check_target, solve_unchecked, verdict_target, PowerMethod,
    SubsetPower,
};
use crate::error::CoreError;

/// A small seeded generator (xoshiro256**, seeded through splitmix64): reproducible random
/// splits without a dependency.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform on [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n), n > 0, without modulo bias (Lemire's method).
    pub fn below(&mut self, n: u64) -> u64 {
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            let low = m as u64;
            if low >= n.wrapping_neg() % n {
                return (m >> 64) as u64;
            }
        }
    }
}

/// Algorithm 2 (eq. 42): γ_n = 1 (communication) iff SINR_com,n ≥ η SINR_rad,n.
pub fn eta_split(sinr_com: &[f64], sinr_rad: &[f64], eta: f64) -> Vec<bool> {
    sinr_com
        .iter()
        .zip(sinr_rad)
        .map(|(&c, &r)| c >= eta * r)
        .collect()
}

/// A uniformly random split with exactly `n_com` communication subcarriers (partial
/// Fisher–Yates).
pub fn random_split(n: usize, n_com: usize, rng: &mut Rng) -> Vec<bool> {
    let mut idx: Vec<usize> = (0..n).collect();
    let mut gamma = vec![false; n];
    for i in 0..n_com.min(n) {
        let j = i + rng.below((n - i) as u64) as usize;
        idx.swap(i, j);
        gamma[idx[i]] = true;
    }
    gamma
}

/// A joint allocation: the split, the power per subcarrier and each subset's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// γ_n: true = communication, false = sensing.
    pub gamma: Vec<bool>,
    /// Power per subcarrier, W.
    pub power: Vec<f64>,
    /// The communication subset (target C_min, gains SINR_com).
    pub com: SubsetPower,
    /// The sensing subset (target I_min, gains SINR_rad).
    pub rad: SubsetPower,
}

impl Joint {
    pub fn feasible(&self) -> bool {
        self.com.feasible && self.rad.feasible
    }
    pub fn total(&self) -> f64 {
        self.com.total + self.rad.total
    }
    pub fn n_com(&self) -> usize {
        self.gamma.iter().filter(|&&g| g).count()
    }
    /// Σ shortfalls, bits: how far an infeasible allocation is from the targets.
    pub fn shortfall(&self) -> f64 {
        self.com.shortfall + self.rad.shortfall
    }
}

/// The validated inputs of problem (41).
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    pub sinr_com: &'a [f64],
    pub sinr_rad: &'a [f64],
    pub c_min: f64,
    pub i_min: f64,
    pub p_max: f64,
}

impl<'a> Problem<'a> {
    /// Checks SINRs (finite, ≥ 0, equal lengths), targets (finite, ≥ 0, a finite sum) and the cap
    /// (> 0, N P_max finite). A
    /// positive subnormal target is raised to 2.2e-308 ([`verdict_target`]), for every method.
    pub fn new(
        sinr_com: &'a [f64],
        sinr_rad: &'a [f64],
        c_min: f64,
        i_min: f64,
        p_max: f64,
    ) -> Result<Self, CoreError> {
        check_gains("sinr_com", sinr_com)?;
        check_gains("sinr_rad", sinr_rad)?;
        if sinr_com.len() != sinr_rad.len() {
            return Err(CoreError::shape(
                "sinr_rad",
                format!("({},) like sinr_com", sinr_com.len()),
                format!("({},)", sinr_rad.len()),
            ));
        }
        check_target("c_min", c_min)?;
        check_target("i_min", i_min)?;
        if !(c_min + i_min).is_finite() {
            // The two shortfalls of an infeasible split add up (docs/model.md §6.3).
            return Err(CoreError::invalid(
                "i_min",
                format!("c_min + i_min must be finite (the total shortfall), got c_min = {c_min:e}, i_min = {i_min:e}"),
            ));
        }
        check_p_max(p_max, sinr_com.len())?;
        Ok(Problem {
            sinr_com,
            sinr_rad,
            c_min: verdict_target(c_min),
            i_min: verdict_target(i_min),
            p_max,
        })
    }

    pub fn len(&self) -> usize {
        self.sinr_com.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sinr_com.is_empty()
    }

    /// Algorithm 3 on a given split: each subset powered by `method` (eqs. 43–49).
    pub fn allocate(&self, gamma: &[bool], method: PowerMethod) -> Joint {
        let mut gc = Vec::with_capacity(gamma.len());
        let mut gr = Vec::with_capacity(gamma.len());
        for (i, &c) in gamma.iter().enumerate() {
            if c {
                gc.push(self.sinr_com[i]);
            } else {
                gr.push(self.sinr_rad[i]);
            }
        }
        let com = solve_unchecked(&gc, self.c_min, self.p_max, method);
        let rad = solve_unchecked(&gr, self.i_min, self.p_max, method);
        let (mut ic, mut ir) = (0, 0);
        let power = gamma
            .iter()
            .map(|&c| {
                if c {
                    ic += 1;
                    com.power[ic - 1]
                } else {
                    ir += 1;
                    rad.power[ir - 1]
                }
            })
            .collect();
        Joint {
            gamma: gamma.to_vec(),
            power,
            com,
            rad,
        }
    }

    /// Checks a number of communication subcarriers: at most N.
    pub fn check_n_com(&self, n_com: usize) -> Result<(), CoreError> {
        if n_com > self.len() {
            return Err(CoreError::invalid(
                "n_com",
                format!("must be <= N = {}, got {n_com}", self.len()),
            ));
        }
        Ok(())
    }

    /// Checks that a split has the problem's length.
    pub fn check_split(&self, gamma: &[bool]) -> Result<(), CoreError> {
        CoreError::check_len("gamma", gamma.len(), self.len())
    }
}

/// Validates η: finite and ≥ 0 (the check of a target).
pub fn check_eta(name: &'static str, eta: f64) -> Result<(), CoreError> {
    check_target(name, eta)
}

/// Algorithms 2 + 3 at one η.
pub fn allocate_eta(p: &Problem<'_>, eta: f64, method: PowerMethod) -> Result<Joint, CoreError> {
    check_eta("eta", eta)?;
    Ok(p.allocate(&eta_split(p.sinr_com, p.sinr_rad, eta), method))
}

/// A random split with `n_com` communication subcarriers, then `method` on each subset.
pub fn allocate_random(
    p: &Problem<'_>,
    n_com: usize,
    seed: u64,
    method: PowerMethod,
) -> Result<Joint, CoreError> {
    p.check_n_com(n_com)?;
    let mut rng = Rng::new(seed);
    Ok(p.allocate(&random_split(p.len(), n_com, &mut rng), method))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alloc::waterfill::WaterFillMethod;

    #[test]
    fn eta_rule_is_eq_42() {
        let g = eta_split(&[1.0, 2.0, 3.0, 0.0], &[1.0, 1.0, 1.0, 0.0], 2.0);
        assert_eq!(g, vec![false, true, true, true]);
    }

    #[test]
    fn random_split_has_the_count_and_covers_all() {
        let mut rng = Rng::new(7);
        let mut hits = [0usize; 10];
        for _ in 0..2000 {
            let g = random_split(10, 3, &mut rng);
            assert_eq!(g.iter().filter(|&&x| x).count(), 3);
            for (h, &x) in hits.iter_mut().zip(&g) {
                *h += x as usize;
            }
        }
        // Each index is chosen with probability 0.3: 600 ± 5 sd (sd ≈ 20.5).
        assert!(
            hits.iter().all(|&h| (h as f64 - 600.0).abs() < 105.0),
            "{hits:?}"
        );
    }

    #[test]
    fn joint_scatters_powers_back() {
        let sc = [5.0, 0.1, 4.0, 0.2];
        let sr = [1.0, 2.0, 1.0, 3.0];
        let p = Problem::new(&sc, &sr, 4.0, 3.0, 50.0).unwrap();
        let j = allocate_eta(&p, 1.0, PowerMethod::WaterFill(WaterFillMethod::Exact)).unwrap();
        assert_eq!(j.gamma, vec![true, false, true, false]);
        assert!(j.feasible());
        assert_eq!(j.power[0], j.com.power[0]);
        assert_eq!(j.power[3], j.rad.power[1]);
        assert!((j.total() - j.power.iter().sum::<f64>()).abs() < 1e-12);
    }

    #[test]
    fn bad_problem_names_the_argument() {
        let a = [1.0, 2.0];
        assert_eq!(
            Problem::new(&a, &[1.0], 1.0, 1.0, 1.0)
                .unwrap_err()
                .argument(),
            "sinr_rad"
        );
        assert_eq!(
            Problem::new(&[f64::INFINITY, 1.0], &a, 1.0, 1.0, 1.0)
                .unwrap_err()
                .argument(),
            "sinr_com"
        );
        assert_eq!(
            Problem::new(&a, &a, f64::NAN, 1.0, 1.0)
                .unwrap_err()
                .argument(),
            "c_min"
        );
        assert_eq!(
            Problem::new(&a, &a, 1.0, -1.0, 1.0).unwrap_err().argument(),
            "i_min"
        );
        assert_eq!(
            Problem::new(&a, &a, 1.0, 1.0, -1.0).unwrap_err().argument(),
            "p_max"
        );
        let p = Problem::new(&a, &a, 1.0, 1.0, 1.0).unwrap();
        assert_eq!(
            allocate_eta(&p, f64::NAN, PowerMethod::Uniform)
                .unwrap_err()
                .argument(),
            "eta"
        );
        assert_eq!(
            allocate_random(&p, 3, 0, PowerMethod::Uniform)
                .unwrap_err()
                .argument(),
            "n_com"
        );
    }
}

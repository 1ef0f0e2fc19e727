//! Joint subcarrier and power allocation (docs/model.md §6, paper Algorithms 2–4).
//!
//! Problem (41): min Σ P_n s.t. Σ γ_n log2(1 + P_n SINR_com,n) ≥ C_min,
//! Σ (1 − γ_n) log2(1 + P_n SINR_rad,n) ≥ I_min, 0 ≤ P_n ≤ P_max, γ_n ∈ {0, 1}.
//!
//! - [`waterfill`](mod@waterfill): one subset, water-filling (exact sorted algorithm and bisection) and uniform
//!   power (Algorithm 3).
//! - [`subcarriers`]: the η rule (Algorithm 2, eq. 42), random splits, a joint allocation on a split.
//! - [`sweep`](mod@sweep): the η sweep (Algorithm 4) and the RACA1–3 baselines.
//! - [`dual`]: the Lagrange dual lower bound and a recovered primal allocation (§6.7).
//!
//! Infeasibility is a status in the result (`feasible`, `shortfall`), never an error and never a
//! silently violated allocation; bad input is a [`CoreError`](crate::CoreError) naming the argument.
mod chain;
pub mod dual;
pub mod subcarriers;
pub mod sweep;
pub mod waterfill;
mod wfchain;

pub use dual::{dual_bound, relaxation_feasible, DualBound, DualStatus};
pub use subcarriers::{
    allocate_eta, allocate_random, eta_split, random_split, Joint, Problem, Rng,
};
pub use sweep::{
    raca, random_draws, sweep, sweep_exact, sweep_on, threshold, Raca, RacaResult, RandomDraws,
    Sweep, SweepPoint, MAX_DRAWS,
};
pub use waterfill::{
    max_rate, sum_rate, uniform, waterfill, PowerMethod, SubsetPower, WaterFillMethod,
};

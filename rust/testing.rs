//! Test support shared by the unit tests and the benches (feature `testing`, on for `cargo
//! test` by `cfg(test)`; the benches require the feature): the paper's frame, one deterministic
//! generator, the transmit blocks, the noise and the scenes. Not part of the core.
use crate::alloc::Rng;
use crate::c64;
use crate::echo::{self, FrameConfig};
use crate::geometry::ArrayFrame;
use crate::locate::als_gn::{GnParams, Region};
use crate::locate::init::InitParams;
use crate::steering::steering;
use std::f64::consts::PI;

/// A 64-bit linear congruential generator (Knuth's MMIX constants): the one deterministic
/// source of the tests and benches.
#[derive(Debug, Clone)]
pub struct Lcg(pub u64);

impl Lcg {
    /// The next state.
    pub fn step(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// Uniform in [0, 1), from the top 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.step() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in (0, 1): the midpoint of the top-53-bit cell.
    pub fn open(&mut self) -> f64 {
        ((self.step() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A QPSK symbol e^{j(π/4 + qπ/2)}, q from the top two bits.
    pub fn qpsk(&mut self) -> c64 {
        c64::cis(PI / 4.0 + (self.step() >> 62) as f64 * PI / 2.0)
    }

    /// A point uniform by area in the half-annulus [5, 50] m, angle in [10°, 170°].
    pub fn point(&mut self) -> nalgebra::Vector2<f64> {
        let d = (25.0 + self.open() * (2500.0 - 25.0)).sqrt();
        let a = f64::to_radians(10.0 + 160.0 * self.open());
        ArrayFrame::default().point(d, a)
    }
}

/// The paper's sensing frame (60 GHz, N_c = 10, M = 10) with `nt` + `nr` antennas.
pub fn paper_cfg(nt: usize, nr: usize) -> FrameConfig {
    FrameConfig {
        carrier_hz: 60e9,
        subcarrier_spacing_hz: 100e6 / 128.0,
        n_sub: 10,
        n_sym: 10,
        n_tx: nt,
        n_rx: nr,
        symbol_time_s: 1.28e-6,
        spacing_m: 3e8 / (2.0 * 60e9),
        c: 3e8,
        frame: ArrayFrame::default(),
    }
}

/// A deterministic pseudo-random transmit block (unit-modulus, QPSK-like phases).
pub fn test_x(cfg: &FrameConfig, seed: u64) -> Vec<c64> {
    let mut r = Lcg(seed);
    r.step();
    (0..cfg.x_len())
        .map(|_| r.qpsk() / (cfg.n_tx as f64).sqrt())
        .collect()
}

/// UE at 20 m, 50°; two buildings; paths longer than the direct round trip: (p, h).
pub fn test_state() -> (Vec<f64>, Vec<c64>) {
    let q = ArrayFrame::default().point(20.0, 50f64.to_radians());
    let p = vec![q.x, q.y, 7.5, 1.1, 2.2, 55.0, 71.0];
    let h = vec![
        c64::new(2.5e-3, 1e-3),
        c64::new(-4e-4, 6e-4),
        c64::new(3e-4, -2e-4),
    ];
    (p, h)
}

/// One noise-free frame of [`test_state`] under the transmit block [`test_x`]`(seed)`, with
/// `n` + `n` antennas.
pub struct TestFrame {
    pub cfg: FrameConfig,
    pub x: Vec<c64>,
    pub p: Vec<f64>,
    pub h: Vec<c64>,
    pub y: Vec<c64>,
}

pub fn test_frame(n: usize, seed: u64) -> TestFrame {
    let cfg = paper_cfg(n, n);
    let x = test_x(&cfg, seed);
    let (p, h) = test_state();
    let y = echo::echo(&cfg, &x, &p, &h).unwrap();
    TestFrame { cfg, x, p, h, y }
}

/// A steered transmit block x_{n,m}[t] = amplitude · a_n(φ_b)[t] s_{n,m} / √N_T, QPSK s from
/// the generator in `state`.
pub fn steered_x(cfg: &FrameConfig, phi_b: f64, state: u64, amplitude: f64) -> Vec<c64> {
    let mut r = Lcg(state);
    let mut x = Vec::with_capacity(cfg.x_len());
    for n in 0..cfg.n_sub {
        let w = steering(cfg.n_tx, cfg.kappa(n), phi_b.cos());
        for _ in 0..cfg.n_sym {
            let sym = r.qpsk();
            x.extend(
                w.iter()
                    .map(|wt| wt * sym * amplitude / (cfg.n_tx as f64).sqrt()),
            );
        }
    }
    x
}

/// x_{n,m}[t] = w_n[t] s_{n,m}, w_n = a_n(φ_b)/√N_T, s deterministic QPSK.
pub fn beam_x(cfg: &FrameConfig, phi_b: f64, seed: u64) -> Vec<c64> {
    steered_x(cfg, phi_b, Lcg(seed).step(), 1.0)
}

/// Deterministic complex Gaussian noise of standard deviation `sigma` per element.
pub fn noise(len: usize, sigma: f64, seed: u64) -> Vec<c64> {
    let mut r = Lcg(seed.wrapping_mul(0x9E3779B97F4A7C15).wrapping_add(7));
    (0..len)
        .map(|_| {
            let (u1, u2) = (r.open(), r.open());
            let rad = (-2.0 * u1.ln()).sqrt() * sigma / 2f64.sqrt();
            c64::cis(2.0 * PI * u2) * rad
        })
        .collect()
}

/// `y` plus deterministic uniform noise, each part in [−scale/2, scale/2).
pub fn uniform_noise(y: &[c64], scale: f64, seed: u64) -> Vec<c64> {
    let mut r = Lcg(seed);
    y.iter()
        .map(|v| {
            let a = r.uniform() - 0.5;
            v + c64::new(a, r.uniform() - 0.5) * scale
        })
        .collect()
}

/// UE at 23 m, 65°, v = 12 m/s, buildings at (31 m, 120°) and (12 m, 30°), gains 1/L² with
/// phases 0, 1, 2 rad: (p, h), K = 2.
pub fn two_building_scene() -> (Vec<f64>, Vec<c64>) {
    let f = ArrayFrame::default();
    let q = f.point(23.0, 65f64.to_radians());
    let b1 = f.point(31.0, 120f64.to_radians());
    let b2 = f.point(12.0, 30f64.to_radians());
    let d = q.norm();
    let l1 = d + (q - b1).norm() + b1.norm();
    let l2 = d + (q - b2).norm() + b2.norm();
    let p = vec![
        q.x,
        q.y,
        12.0,
        120f64.to_radians(),
        30f64.to_radians(),
        l1,
        l2,
    ];
    let h = [2.0 * d, l1, l2]
        .iter()
        .enumerate()
        .map(|(i, l)| c64::cis(i as f64) / (l * l))
        .collect();
    (p, h)
}

/// The scene of the initialiser's timing and profiling benches (K = 2): state, gains, steered
/// transmit block and noise-free echo.
pub fn timing_scene(cfg: &FrameConfig) -> (Vec<f64>, Vec<c64>, Vec<c64>, Vec<c64>) {
    let q = ArrayFrame::default().point(23.0, 65f64.to_radians());
    let p = vec![q.x, q.y, 12.0, 2.0, 0.6, 80.0, 90.0];
    let h = vec![
        c64::new(1e-3, 0.0),
        c64::new(2e-4, 1e-4),
        c64::new(-1e-4, 1e-4),
    ];
    let x = steered_x(cfg, 68f64.to_radians(), 1u64.wrapping_add(99), 1.0);
    let y = echo::echo(cfg, &x, &p, &h).unwrap();
    (p, h, x, y)
}

/// The initialiser and the fit bounded to IDR excess lengths of 110 m (the paper cell's).
pub fn bounded_params() -> (InitParams, GnParams) {
    let ip = InitParams {
        extra_length: 110.0,
        ..InitParams::default()
    };
    let gn = GnParams {
        max_excess_length: 110.0,
        ..GnParams::default()
    };
    (ip, gn)
}

/// The paper cell: the UE 5–50 m from the array, at 10°–170°.
pub fn paper_region() -> Region {
    Region {
        d_min: 5.0,
        d_max: 50.0,
        angle_min: 10f64.to_radians(),
        angle_max: 170f64.to_radians(),
    }
}

/// The initialiser searching the paper cell ([`paper_region`]), other settings by default.
pub fn paper_init() -> InitParams {
    let r = paper_region();
    InitParams {
        d_min: r.d_min,
        d_max: r.d_max,
        angle_min: r.angle_min,
        angle_max: r.angle_max,
        ..InitParams::default()
    }
}

/// A random instance of problem (41) (docs/model.md §6): SINR_com per watt log-uniform on
/// [0.1, 100], SINR_rad per watt uniform on [0.5, 10], from the core's generator.
pub fn sinr_instance(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let c = (0..n)
        .map(|_| 10f64.powf(-1.0 + 3.0 * rng.uniform()))
        .collect();
    let r = (0..n).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
    (c, r)
}

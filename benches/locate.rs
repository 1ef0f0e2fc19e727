//! Criterion benchmarks of one frame, stage by stage (were ignored timing tests of
//! `rust/locate/init.rs` and `rust/locate/mod.rs`): the initialiser's coarse DR search and its
//! next-path search, one state evaluation, a cold proposed locate (noise-free and, the
//! profiling target, noisy), and the subspace baselines with one and three paths, at 8 + 8
//! antennas, K = 2. The column builders, the least squares and the normal equations are in
//! `benches/kernels.rs`.
//!
//! Run: `cargo bench --bench locate`; for a profiler (`valgrind --tool=callgrind`), the noisy
//! locate alone: `cargo bench --bench locate -- --profile-time 10 locate_noisy`.
use criterion::{criterion_group, criterion_main, Criterion};
use irslc::locate::als_gn::{self, GnParams};
use irslc::locate::init::{self, InitParams, Search};
use irslc::locate::structured::Frame;
use irslc::locate::{SubspaceParams, ESPRIT, MUSIC};
use irslc::testing::{beam_x, bounded_params, paper_cfg, test_state, timing_scene, uniform_noise};
use irslc::{c64, echo};
use std::hint::black_box;

fn stages(c: &mut Criterion) {
    let cfg = paper_cfg(8, 8);
    let (p, _, x, y) = timing_scene(&cfg);
    let ip = InitParams::default();
    let gn = GnParams::default();
    c.bench_function("init/coarse_dr", |b| {
        b.iter(|| init::coarse_dr(&cfg, &x, black_box(&y), &ip))
    });
    let sr = Search::new(&cfg, &ip);
    c.bench_function("init/next_paths", |b| {
        b.iter(|| init::next_paths(&sr, black_box(&y[..cfg.n_sub * cfg.n_rx]), &p[..3], 3))
    });
    let fr = Frame::new(&cfg, &x, &y);
    c.bench_function("init/evaluate", |b| {
        b.iter(|| als_gn::evaluate(&fr, black_box(&p), 1e9).unwrap())
    });
    c.bench_function("init/locate_cold", |b| {
        b.iter(|| init::locate_proposed(&cfg, &x, black_box(&y), 2, None, &ip, &gn).unwrap())
    });
    // the profiling target: noisy, with the scene's excess-length bound
    let noisy: Vec<c64> = uniform_noise(&y, 2e-6, 5);
    let (ip, gn) = bounded_params();
    c.bench_function("init/locate_noisy", |b| {
        b.iter(|| init::locate_proposed(&cfg, &x, black_box(&noisy), 2, None, &ip, &gn).unwrap())
    });
}

fn subspace(c: &mut Criterion) {
    let cfg = paper_cfg(8, 8);
    let (p, h) = test_state();
    let x = beam_x(&cfg, f64::to_radians(53.0), 5);
    let y = echo::echo(&cfg, &x, &p, &h).unwrap();
    let params = SubspaceParams::default();
    for k1 in [1, 3] {
        c.bench_function(&format!("subspace/music/{k1}"), |b| {
            b.iter(|| {
                MUSIC
                    .estimate(&cfg, black_box(&y), &x, k1, &params)
                    .unwrap()
            })
        });
        c.bench_function(&format!("subspace/esprit/{k1}"), |b| {
            b.iter(|| {
                ESPRIT
                    .estimate(&cfg, black_box(&y), &x, k1, &params)
                    .unwrap()
            })
        });
    }
}

criterion_group! {
    name = locate;
    config = Criterion::default().sample_size(20);
    targets = stages, subspace
}
criterion_main!(locate);

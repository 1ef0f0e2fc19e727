//! Allocation kernels: water-filling (exact vs bisection) over N, the η sweep at N = 128 (exact
//! over every distinct split vs the preset's 200-point grid, side by side), the exact sweep with
//! water-filling over N, the dual bound over N.
//! Run: `cargo bench --bench alloc`; the dual bound alone, wall and CPU time:
//! `cargo bench --bench alloc -- dual_bound`.
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use irslc::alloc::{
    dual_bound, max_rate, sweep, sweep_exact, waterfill, PowerMethod, Problem, Rng, WaterFillMethod,
};
use irslc::testing::sinr_instance;
use std::hint::black_box;

fn bench_waterfill(c: &mut Criterion) {
    let mut group = c.benchmark_group("waterfill");
    for n in [16usize, 128, 1024, 8192] {
        let (g, _) = sinr_instance(1, n);
        let target = 0.4 * max_rate(&g, 50.0);
        for (name, m) in [
            ("exact", WaterFillMethod::Exact),
            ("bisection", WaterFillMethod::Bisection),
        ] {
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| waterfill(black_box(&g), black_box(target), 50.0, m).unwrap())
            });
        }
    }
    group.finish();
}

fn bench_sweep(c: &mut Criterion) {
    let (sc, sr) = sinr_instance(2, 128);
    let etas: Vec<f64> = (0..100)
        .map(|i| 0.02 * (2500f64).powf(i as f64 / 99.0))
        .collect();
    let p = Problem::new(&sc, &sr, 200.0, 300.0, 50.0).unwrap();
    let mut group = c.benchmark_group("sweep_n128_k100");
    group.bench_function("waterfill", |b| {
        b.iter(|| sweep(black_box(&p), black_box(&etas), PowerMethod::WATERFILL).unwrap())
    });
    group.bench_function("uniform", |b| {
        b.iter(|| sweep(black_box(&p), black_box(&etas), PowerMethod::Uniform).unwrap())
    });
    group.bench_function("dual_bound", |b| b.iter(|| dual_bound(black_box(&p))));
    group.finish();
}

/// Issue 9: the exact sweep (≤ N + 1 splits) against the preset's 200-point geometric grid on
/// [1, 1e7], on gains with the preset's spread (SINR_com 1e1..1e4 /W, SINR_rad 0.5..10 /W).
fn bench_exact_vs_grid(c: &mut Criterion) {
    let mut rng = Rng::new(9);
    let sc: Vec<f64> = (0..128)
        .map(|_| 10f64.powf(1.0 + 3.0 * rng.uniform()))
        .collect();
    let sr: Vec<f64> = (0..128).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
    let etas: Vec<f64> = (0..200)
        .map(|i| 10f64.powf(7.0 * i as f64 / 199.0))
        .collect();
    let p = Problem::new(&sc, &sr, 200.0, 550.0, 50.0).unwrap();
    let mut group = c.benchmark_group("sweep_n128_exact_vs_grid200");
    group.bench_function("exact", |b| {
        b.iter(|| sweep_exact(black_box(&p), PowerMethod::WATERFILL))
    });
    group.bench_function("grid200", |b| {
        b.iter(|| sweep(black_box(&p), black_box(&etas), PowerMethod::WATERFILL).unwrap())
    });
    group.finish();
}

/// Issue 10: the exact sweep with water-filling over N (every distinct split; the chain of nested
/// subsets of docs/model.md §6.4, O(log² N) per split; it was O(N) per split, 2.3 s at N = 8192).
fn bench_exact_waterfill(c: &mut Criterion) {
    let mut group = c.benchmark_group("sweep_exact_waterfill");
    group.sample_size(10);
    for n in [128usize, 1024, 8192] {
        let (sc, sr) = sinr_instance(4, n);
        let f = n as f64 / 128.0;
        let p = Problem::new(&sc, &sr, 200.0 * f, 300.0 * f, 50.0).unwrap();
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| sweep_exact(black_box(&p), PowerMethod::WATERFILL))
        });
    }
    group.finish();
}

/// CPU time of the calling thread in ns (Linux: the first field of
/// /proc/thread-self/schedstat), so a loaded machine's waiting does not count.
struct CpuTime(WallTime);

fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

impl Measurement for CpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        self.0.formatter()
    }
}

/// The dual bound over N (targets scaled with N so the instance stays feasible), recovery
/// included: wall time (`dual_bound`) and CPU time of the thread (`dual_bound_cpu`).
fn bench_dual(c: &mut Criterion) {
    fn run<M: Measurement>(c: &mut Criterion<M>, name: &str) {
        let mut group = c.benchmark_group(name);
        group.sample_size(10);
        for n in [128usize, 10_000, 100_000, 1_000_000] {
            let (sc, sr) = sinr_instance(3, n);
            let f = n as f64 / 128.0;
            let p = Problem::new(&sc, &sr, 200.0 * f, 300.0 * f, 50.0).unwrap();
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| dual_bound(black_box(&p)))
            });
        }
        group.finish();
    }
    run(c, "dual_bound");
    run(
        &mut Criterion::default()
            .with_measurement(CpuTime(WallTime))
            .configure_from_args(),
        "dual_bound_cpu",
    );
}

criterion_group!(
    benches,
    bench_waterfill,
    bench_sweep,
    bench_exact_vs_grid,
    bench_exact_waterfill,
    bench_dual
);
criterion_main!(benches);

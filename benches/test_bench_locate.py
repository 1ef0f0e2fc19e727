"""pytest-benchmark: Algorithm 1 in Rust against the plain-NumPy reference, same frames, same run.

Run with ``python -m pytest benches/test_bench_locate.py --benchmark-enable -s``.

* Rust ``locate_batch`` at T = 1000 frames (paper preset, 8 + 8, K = 2, noisy, priors σ = 1 m,
  2 m/s), all threads of the default rayon pool;
* the NumPy reference (``tests/reference/locate_ref.py``) of the same algorithm on the first
  ``N_NUMPY`` of the same frames, scaled per frame (it is ~50× slower, a full T = 1000 run would
  take many minutes);
* Rust on 1 thread vs 2 threads: ``RAYON_NUM_THREADS`` is set in a subprocess (rayon's global
  pool is fixed at first use), each timing the same ``N_THREADS`` frames (best of 2 runs);
* one ``locate`` call (8 + 8, K = 2, with a prior), median over rounds.

The last test prints the ratios (per-frame Rust vs NumPy, 2 vs 1 thread, single-locate median).
The issue's targets are ≥ 30× (Rust vs NumPy) and ≥ 1.6× (2 vs 1 thread); they are printed, not
asserted, since timings depend on the machine's load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import irslc
from irslc.localization import draw_prior, locate, locate_batch

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
from reference import locate_ref as lref  # noqa: E402

SEED = 20261214
T = 1000
N_NUMPY = 50
N_THREADS = 200
RESULTS: dict[str, float] = {}


def make_frames(n: int):
    """The benchmark frames: seeded paper-preset draws (docs/model.md §2), noisy echoes, priors."""
    s = irslc.Scenario.paper()
    rng = np.random.default_rng(SEED)
    trials = irslc.draw_trials(s, n, rng)
    echo = irslc.simulate_echoes(s, trials, rng, noise=True)
    priors = np.array([draw_prior(s, t, rng) for t in trials])
    return s, echo, priors


@pytest.fixture(scope="module")
def frames():
    return make_frames(T)


def _median(benchmark) -> float | None:
    st = getattr(benchmark, "stats", None)
    return None if st is None else float(st.stats.median)


def test_rust_locate_batch_1000(benchmark, frames):
    s, echo, priors = frames
    out = benchmark.pedantic(
        locate_batch, args=(echo, s), kwargs={"priors": priors}, rounds=2, iterations=1
    )
    assert out.position.shape == (T, 2)
    med = _median(benchmark)
    if med is not None:
        RESULTS["rust_per_frame"] = med / T


def test_numpy_reference_subset(benchmark, frames):
    s, echo, priors = frames
    n = N_NUMPY
    out = benchmark.pedantic(
        lref.locate_batch, args=(s, echo.y[:n], echo.x[:n], priors[:n]), rounds=1, iterations=1
    )
    rust = locate_batch(s, (echo.y[:n], echo.x[:n]), priors=priors[:n])
    diff = np.linalg.norm(np.array([f.p[:2] for f in out]) - rust.position, axis=1)
    print(f"\nreference vs Rust on the {n} frames: {np.mean(diff <= 1e-3):.0%} agree to 1 mm")
    med = _median(benchmark)
    if med is not None:
        RESULTS["numpy_per_frame"] = med / n


_CHILD = """
import json, sys, time
sys.path.insert(0, {benches!r})
from test_bench_locate import make_frames
from irslc.localization import locate_batch
s, echo, priors = make_frames({n})
locate_batch(s, (echo.y[:2], echo.x[:2]), priors=priors[:2])  # warm-up (pool start)
best = float("inf")
for _ in range(2):
    t0 = time.perf_counter()
    locate_batch(s, echo, priors=priors)
    best = min(best, time.perf_counter() - t0)
print(json.dumps(best))
"""


def _timed_child(threads: int, n: int) -> float:
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    code = _CHILD.format(benches=str(HERE), n=n)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_rust_threads_1_vs_2():
    t1 = _timed_child(1, N_THREADS)
    t2 = _timed_child(2, N_THREADS)
    RESULTS["threads_1"] = t1
    RESULTS["threads_2"] = t2
    print(f"\n{N_THREADS} frames: 1 thread {t1:.2f} s, 2 threads {t2:.2f} s, ratio {t1 / t2:.2f}")
    assert t1 > 0 and t2 > 0


def test_single_locate(benchmark, frames):
    s, echo, priors = frames
    e0, p0 = echo[0], priors[0]
    out = benchmark.pedantic(locate, args=(e0, s), kwargs={"prior": p0}, rounds=30, iterations=1)
    assert out.position.shape == (2,)
    med = _median(benchmark)
    if med is not None:
        RESULTS["single_locate"] = med


def test_report():
    """Prints the figures gathered above (run the whole module)."""
    r = RESULTS
    lines = [f"load average: {os.getloadavg()}, cpus: {os.cpu_count()}, {time.ctime()}"]
    if "rust_per_frame" in r and "numpy_per_frame" in r:
        lines.append(
            f"per frame: Rust {r['rust_per_frame'] * 1e3:.2f} ms (T = {T}, median of 2), NumPy "
            f"{r['numpy_per_frame'] * 1e3:.1f} ms (first {N_NUMPY} frames, scaled per frame): "
            f"Rust / NumPy speed ratio {r['numpy_per_frame'] / r['rust_per_frame']:.1f}×"
        )
    if "threads_1" in r:
        lines.append(
            f"threads ({N_THREADS} frames, best of 2): 1 → {r['threads_1']:.2f} s, 2 → "
            f"{r['threads_2']:.2f} s, speed-up {r['threads_1'] / r['threads_2']:.2f}×"
        )
    if "single_locate" in r:
        lines.append(f"single locate (8+8, K=2, prior): median {r['single_locate'] * 1e3:.2f} ms")
    print("\n" + "\n".join(lines))

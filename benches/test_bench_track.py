"""pytest-benchmark: a warm-started frame of the tracker (issue 14) against today's ``locate``
with a prior and a plain SciPy ``least_squares`` from the same start; the tracker update
against a warm frame. Same frames, same run.

Run with ``python -m pytest benches/test_bench_track.py --benchmark-enable -s``; the frames'
seed is 20261216, or ``IRSLC_BENCH_SEED`` when set (the README's range is over 20261216, 4711
and 90909).

Frames: paper preset (8 + 8, K = 2), ``N`` noisy echoes of seeded draws with the beam at the
true angle + 3°. The start of every method is a tracker-like prediction: the true state plus
Gaussian errors of σ = 2 cm per position axis, 0.5 m/s in speed, 0.2° per IDR angle and 5 cm per
IDR length (the tracked σ of docs/model.md §10 is 1–5 cm). ``locate`` gets the (x, y, v) part
as its prior; the warm fit (``irslc.tracking.locate_warm``: one fit, its K exchanges and the
residual test) and SciPy get the whole state. Every method runs on the same ``N`` frames (a
warm frame's time varies by a factor 5 with the DR ↔ IDR exchanges it runs, so a ratio over
different frames would compare different mixes), each timed as the median of several rounds
(10 for the warm fit, 3 for the others: a round of 40 warm frames lasts about 25 ms, short enough
for a noisy neighbour to spoil one). The last test prints the ratios and the
median position errors (accuracy must be the same or better for the warm fit).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import irslc
from irslc.tracking import Tracker, locate_warm, measurement_covariance

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
from reference import locate_ref as lref  # noqa: E402
from reference import track_ref  # noqa: E402

SEED = int(os.environ.get("IRSLC_BENCH_SEED", "20261216"))
N = 40
RESULTS: dict[str, float] = {}
ERRORS: dict[str, np.ndarray] = {}


@pytest.fixture(scope="module")
def frames():
    s = irslc.Scenario.paper()
    rng = np.random.default_rng(SEED)
    trials = irslc.draw_trials(s, N, rng)
    echoes = [irslc.simulate_echo(s, t, rng) for t in trials]
    k = s.n_scatterers
    scale = np.r_[0.02, 0.02, 0.5, np.full(k, np.radians(0.2)), np.full(k, 0.05)]
    starts = [t.state_vector() + scale * rng.standard_normal(3 + 2 * k) for t in trials]
    return s, trials, echoes, starts


def _median(benchmark) -> float | None:
    st = getattr(benchmark, "stats", None)
    return None if st is None else float(st.stats.median)


def _errors(positions, trials) -> np.ndarray:
    return np.linalg.norm(np.array(positions) - np.array([t.ue_position for t in trials]), axis=1)


def test_warm_frame(benchmark, frames):
    s, trials, echoes, starts = frames

    def run():
        return [locate_warm(e, s, p, prior=p[:3]) for e, p in zip(echoes, starts, strict=True)]

    fixes = benchmark.pedantic(run, rounds=10, iterations=1)
    ERRORS["warm"] = _errors([f.location.position for f in fixes], trials)
    RESULTS["warm_cold_share"] = float(np.mean([f.mode == "cold" for f in fixes]))
    med = _median(benchmark)
    if med is not None:
        RESULTS["warm"] = med / N


def test_locate_with_prior(benchmark, frames):
    s, trials, echoes, starts = frames

    def run():
        return [irslc.locate(s, e, prior=p[:3]) for e, p in zip(echoes, starts, strict=True)]

    locs = benchmark.pedantic(run, rounds=3, iterations=1)
    ERRORS["locate"] = _errors([x.position for x in locs], trials)
    med = _median(benchmark)
    if med is not None:
        RESULTS["locate"] = med / N


def test_scipy_least_squares(benchmark, frames):
    s, trials, echoes, starts = frames
    fr = lref.frame_of(s)

    def run():
        return [
            track_ref.scipy_fit(fr, e.x, e.y, p)[0] for e, p in zip(echoes, starts, strict=True)
        ]

    ps = benchmark.pedantic(run, rounds=3, iterations=1)
    ERRORS["scipy"] = _errors([p[:2] for p in ps], trials)
    med = _median(benchmark)
    if med is not None:
        RESULTS["scipy"] = med / N


def test_tracker_update(benchmark, frames):
    s, trials, echoes, starts = frames
    fix = locate_warm(echoes[0], s, starts[0]).location
    r = measurement_covariance(s, echoes[0], fix)
    z = np.r_[fix.position, fix.speed]

    def setup():
        # the tracker is built once per track (from its acquisition fix), not per frame: its
        # construction is set up outside the timed frames
        return (Tracker.from_location(s, fix, r),), {}

    def step(tr):
        for _ in range(10):
            tr.predict()
            tr.update(z, r)
        return tr

    benchmark.pedantic(step, setup=setup, rounds=50, iterations=1)
    med = _median(benchmark)
    if med is not None:
        RESULTS["update"] = med / 10


def test_interleaved_ratios(frames):
    """The same ratios from interleaved timings: per frame, the warm fit (best of 3), SciPy and
    ``locate`` with a prior back to back, so that a machine whose speed drifts between the
    tests above (a shared host: their ratio moved from 11x to 32x between runs minutes apart)
    slows all three alike. Ratios of the sums over the frames. The tracker's predict + update
    too (best of 3 rounds of 10, a tracker built from the frame's warm fix before each round,
    as the separate test above), and the update alone within those rounds (the acceptance's
    "tracker update"; the pair is the conservative figure). Also the warm frame's first fit
    alone through the public one-fit API (``irslc.localization.fit_state`` from the start, with
    its input checks, without the DR ↔ IDR exchanges and the residual test), the like-for-like
    peer of SciPy's one fit."""
    from irslc.localization import fit_state

    s, trials, echoes, starts = frames
    fr = lref.frame_of(s)
    tw = ts = tl = t1 = tu = to = 0.0
    n_u = 0
    for e, p in zip(echoes, starts, strict=True):
        fix = locate_warm(e, s, p, prior=p[:3]).location
        # None when the FIM at the fix is singular (a path merged with the DR): no update
        r = measurement_covariance(s, e, fix)
        z = np.r_[fix.position, fix.speed]
        best = best1 = best_u = best_o = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            locate_warm(e, s, p, prior=p[:3])
            best = min(best, time.perf_counter() - t0)
            t0 = time.perf_counter()
            fit_state(s, e, p)
            best1 = min(best1, time.perf_counter() - t0)
            if r is not None:
                tr = Tracker.from_location(s, fix, r)  # built once per track, not timed
                only = 0.0
                t0 = time.perf_counter()
                for _ in range(10):
                    tr.predict()
                    t2 = time.perf_counter()
                    tr.update(z, r)
                    only += time.perf_counter() - t2
                best_u = min(best_u, (time.perf_counter() - t0) / 10)
                best_o = min(best_o, only / 10)
        tw += best
        t1 += best1
        if r is not None:
            tu += best_u
            to += best_o
            n_u += 1
        t0 = time.perf_counter()
        track_ref.scipy_fit(fr, e.x, e.y, p)
        ts += time.perf_counter() - t0
        t0 = time.perf_counter()
        irslc.locate(s, e, prior=p[:3])
        tl += time.perf_counter() - t0
    RESULTS["interleaved"] = (tw / N, ts / tw, tl / tw, ts / t1, (tu / n_u) / (tw / N),
                              (to / n_u) / (tw / N))  # fmt: skip


def test_report():
    """Prints the ratios gathered above (run the whole module)."""
    r = RESULTS
    lines = [f"load average: {os.getloadavg()}, cpus: {os.cpu_count()}, {time.ctime()}"]
    if "warm" in r:
        lines.append(f"warm frame: {1e3 * r['warm']:.2f} ms (cold fallback on"
                     f" {100 * r['warm_cold_share']:.0f} % of the {N} frames)")  # fmt: skip
    if "warm" in r and "locate" in r:
        lines.append(f"locate with a prior: {1e3 * r['locate']:.1f} ms -> warm is"
                     f" {r['locate'] / r['warm']:.1f}x faster")  # fmt: skip
    if "warm" in r and "scipy" in r:
        lines.append(f"SciPy least_squares (the same {N} frames): {1e3 * r['scipy']:.1f} ms ->"
                     f" warm is {r['scipy'] / r['warm']:.1f}x faster")  # fmt: skip
    if "warm" in r and "update" in r:
        lines.append(f"tracker predict + update: {1e6 * r['update']:.0f} us ="
                     f" {100 * r['update'] / r['warm']:.1f} % of a warm frame")  # fmt: skip
    if "interleaved" in r:
        w, rs, rl, r1, ru, ro = r["interleaved"]
        lines.append(f"interleaved: warm frame {1e3 * w:.2f} ms; SciPy {rs:.1f}x, locate with a"
                     f" prior {rl:.1f}x the warm frame's time; SciPy {r1:.1f}x the time of one"
                     f" fit_state; tracker predict + update {100 * ru:.1f} % (the update"
                     f" alone {100 * ro:.1f} %) of a warm frame")  # fmt: skip
    for k, e in ERRORS.items():
        lines.append(f"median position error {k}: {1e3 * np.median(e):.1f} mm (n = {e.size})")
    print("\n" + "\n".join(lines))

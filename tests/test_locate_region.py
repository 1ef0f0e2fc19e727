"""Issue 9, parts 3 and 4: Algorithm 1 stays in the scene, and a full-aperture MUSIC on one path.

(1) Algorithm 1 is confined to the scene's UE region (docs/model.md §4): no estimate outside
    the angle sector or the annulus [d_min, R], on drawn frames, on frames whose UE sits at the
    ends of the sector or the edge of the cell (where the search used to run to endfire or
    past R), with and without priors.
(2) Its estimate is checked against a fit started from the true state (the same confined fit,
    ``irslc.localization.fit_state``): on one frame of the failing kind and over 300 frames.
(3) With K = 0 the package's MUSIC uses the whole array (no smoothing) and matches a plain
    full-array 1-D MUSIC written from docs/model.md (``tests/reference/music_ref.py``).
(4) The ``smoothing`` option is validated.

Seeds are fresh (not used while tuning the search): 9101…9111.
"""

from __future__ import annotations

import numpy as np
import pytest

import irslc
from irslc.localization import fit_state, locate, locate_batch

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import locate_ref, music_ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import locate_ref, music_ref

REL = 1e-9  # cost above the truth-started fit by more than this (relative) = a worse minimum


def _scenario(n_ant: int, **changes) -> irslc.Scenario:
    return irslc.Scenario.paper().replace(n_tx=n_ant, n_rx=n_ant, **changes)


def _outside(s: irslc.Scenario, est) -> np.ndarray:
    """Estimates outside the sector or the annulus [d_min, R] (bool per frame)."""
    q = np.atleast_2d(est.position) - np.array(s.bs_position_m)
    d = np.linalg.norm(q, axis=1)
    a = np.degrees(np.atleast_1d(est.aoa))
    depth = q @ np.array(s.normal)
    return (
        (a < s.angle_min_deg)
        | (a > s.angle_max_deg)
        | (d < s.min_distance_m)
        | (d > s.cell_radius_m)
        | (depth <= 0)
    )


def _edge_trials(s: irslc.Scenario, rng: np.random.Generator, n: int) -> list:
    """UEs at the ends of the sector (within 1.5° of 10° or 170°, 35–50 m: the aliasing of the
    two endfire directions at d_A = λ/2 sent the search there) and at the cell edge (49–50 m)."""
    out = []
    for i in range(n):
        kind = i % 3
        if kind == 0:
            angle = s.angle_min_deg + 1.5 * rng.random()
        elif kind == 1:
            angle = s.angle_max_deg - 1.5 * rng.random()
        else:
            angle = s.angle_min_deg + (s.angle_max_deg - s.angle_min_deg) * rng.random()
        dist = 49.0 + rng.random() if kind == 2 else 35.0 + 15.0 * rng.random()
        out.append(irslc.draw_trial(s, rng, distance=dist, angle=np.radians(angle)))
    return out


@pytest.mark.parametrize("n_ant", [8, 4], ids=["8+8", "4+4"])
def test_no_estimate_outside_the_sector_or_the_cell(n_ant):
    """300 drawn frames and 150 edge frames, cold; the edge frames again with the true state as
    prior (the failure of issue 9 returned the same outside point with and without it)."""
    s = _scenario(n_ant)
    rng = np.random.default_rng(9101 + n_ant)
    drawn = irslc.draw_trials(s, 300, rng)
    edge = _edge_trials(s, rng, 150)
    e_drawn = irslc.simulate_echoes(s, drawn, rng)
    e_edge = irslc.simulate_echoes(s, edge, rng)
    truth = np.array([[*t.ue_position, t.ue_speed] for t in edge])
    cold = locate_batch(s, e_drawn)
    cold_edge = locate_batch(s, e_edge)
    primed = locate_batch(s, e_edge, priors=truth)
    counts = [int(_outside(s, b).sum()) for b in (cold, cold_edge, primed)]
    print(f"\n{n_ant}+{n_ant}: outside (drawn, edge, edge with true prior): {counts}")
    assert counts == [0, 0, 0]


def _failing_frame():
    """The frame of the failing kind (found on the code before the region, seed [77, 146] of
    a search over seeds): UE at 15.2 m, 13.3°; the unconfined search returned AoA 180° (the
    other endfire, aliased) 30 m away, with a cost 81 % above the truth-started fit's."""
    s = _scenario(8)
    t = irslc.draw_trial(s, np.random.default_rng([77, 146]))
    e = irslc.simulate_echo(s, t, np.random.default_rng([78, 146]))
    return s, t, e


def test_failing_frame_matches_the_truth_started_fit():
    s, t, e = _failing_frame()
    est = locate(s, e)
    ref = fit_state(s, e, t.state_vector())
    err = np.linalg.norm(est.position - t.ue_position)
    print(
        f"\nfailing frame: AoA {np.degrees(est.aoa):.2f}° (true {np.degrees(t.aoas[0]):.2f}°), "
        f"error {err:.3f} m, cost {est.cost:.6e} vs truth-started {ref.cost:.6e}"
    )
    assert not _outside(s, est).any()
    assert est.cost <= ref.cost * (1 + REL)
    assert err < 1.0


def test_cluster_starts_escape_a_sidelobe_minimum():
    """A 4 + 4 frame from a tuning seed (9105, frame 278; docs/model.md §4 "Cluster starts"):
    the DR and both IDR paths lie within 6 m of path length and 26° of each other, in one
    resolution cell. The search of before returned a UE 12 m off (AoA 82.8°, true 107.2°),
    seen through a sidelobe of the transmit beam, with gains 3–30× the path-loss law, at a cost
    67 % above the truth-started fit's. The cluster starts (IDR paths re-placed around the DR)
    escape it."""
    s = _scenario(4)
    rng = np.random.default_rng(9105)
    trials = irslc.draw_trials(s, 1000, rng)  # frame 278 of the 1000 frames of seed 9105
    echoes = irslc.simulate_echoes(s, trials, rng)
    t, e = trials[278], echoes[278]
    est = locate(s, e)
    ref = fit_state(s, e, t.state_vector())
    err = np.linalg.norm(est.position - t.ue_position)
    print(f"\nframe 278: error {err:.3f} m, cost {est.cost:.6e} vs truth-started {ref.cost:.6e}")
    assert est.cost <= ref.cost * (1 + REL)
    assert err < 1.0


def test_cost_not_above_the_truth_started_fit():
    """600 frames at 4 + 4 (where local minima are commonest), cold: the estimate's cost may
    exceed that of the confined fit started from the true state in at most 15 frames (2.5 %).
    On 1000 frames of another seed the unconfined search of before did so in 4.2 % (42, against
    the unconfined truth-started fit; 25 expected here, P(≤ 15) ≈ 2 %), the confined search in
    0.6 % (6); on a third seed 1.7 % (5 of 300), so the limit leaves room for that spread."""
    s = _scenario(4)
    rng = np.random.default_rng(9111)
    trials = irslc.draw_trials(s, 600, rng)
    echoes = irslc.simulate_echoes(s, trials, rng)
    est = locate_batch(s, echoes)
    ref = np.array([fit_state(s, echoes[i], t.state_vector()).cost for i, t in enumerate(trials)])
    above = np.flatnonzero(est.cost > ref * (1 + REL))
    print(f"\n4+4: {above.size}/600 above the truth-started fit: {above.tolist()}")
    assert above.size <= 15
    assert not _outside(s, est).any()


def test_fit_state_confined_and_free():
    """``fit_state`` from the truth: confined it stays in the region; free it may leave it."""
    s = _scenario(8)
    rng = np.random.default_rng(9106)
    t = irslc.draw_trial(s, rng, distance=49.95, angle=np.radians(60.0))
    e = irslc.simulate_echo(s, t, rng)
    conf = fit_state(s, e, t.state_vector())
    free = fit_state(s, e, t.state_vector(), constrained=False)
    assert not _outside(s, conf).any()
    assert free.cost <= conf.cost * (1 + REL)
    assert conf.converged and free.converged
    with pytest.raises(irslc.InvalidInputError, match="p0"):
        fit_state(s, e, t.state_vector()[:4])


# ------------------------------------------------------------------------------------------
# (3) MUSIC on one path: the whole aperture
# ------------------------------------------------------------------------------------------

N_MUSIC = 1000
"""Frames per array. The ratio of the two medians (same frames) has a paired-bootstrap
standard deviation of about 1.2 % at 3000 frames (95 % interval 0.956–1.008 around 0.977 at
8 + 8), so about 2.3 % at 1000: the limit 1.05 is ~3σ above the value measured on other seeds,
and the smoothed MUSIC of before (1.25–1.28) fails it by ~10σ."""


@pytest.mark.parametrize("n_ant", [8, 4], ids=["8+8", "4+4"])
def test_single_path_music_matches_a_plain_full_array_music(n_ant):
    s = _scenario(n_ant, n_scatterers=0)
    rng = np.random.default_rng(9107 + n_ant)
    trials = irslc.draw_trials(s, N_MUSIC, rng)
    echoes = irslc.simulate_echoes(s, trials, rng)
    phi = np.array([t.aoas[0] for t in trials])
    plain = np.abs(music_ref.music_aoa_batch(locate_ref.frame_of(s), echoes.y) - phi)
    pkg = np.abs(locate_batch(s, echoes, method="music").aoa - phi)
    smoothed = np.abs(locate_batch(s, echoes, method="music", smoothing=True).aoa - phi)
    ratio = np.median(pkg) / np.median(plain)
    ratio_smoothed = np.median(smoothed) / np.median(plain)
    print(
        f"\n{n_ant}+{n_ant} K=0: median AoA error plain MUSIC {np.degrees(np.median(plain)):.4f}°,"
        f" package {ratio:.3f}× (smoothing=True {ratio_smoothed:.3f}×)"
    )
    assert ratio <= 1.05
    assert ratio_smoothed > ratio  # the option reaches the Rust


# ------------------------------------------------------------------------------------------
# (4) the smoothing option
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["yes", 1, 0, 1.0, "True", [True]])
def test_bad_smoothing_values_raise_value_error_naming_it(bad):
    s = _scenario(8, n_scatterers=0)
    t = irslc.draw_trial(s, 9108)
    e = irslc.simulate_echo(s, t, 9109)
    with pytest.raises(irslc.InvalidInputError, match="smoothing"):
        locate(s, e, method="music", smoothing=bad)
    with pytest.raises(irslc.InvalidInputError, match="smoothing"):
        locate_batch(s, irslc.simulate_echoes(s, [t], 9109), method="esprit", smoothing=bad)


def test_smoothing_option_rules():
    s0 = _scenario(8, n_scatterers=0)
    s2 = _scenario(8)
    t0, t2 = irslc.draw_trial(s0, 9108), irslc.draw_trial(s2, 9108)
    e0, e2 = irslc.simulate_echo(s0, t0, 9109), irslc.simulate_echo(s2, t2, 9109)
    for method in ("music", "esprit"):
        for smoothing in (None, True, False):
            est = locate(s0, e0, method=method, smoothing=smoothing)
            assert np.linalg.norm(est.position - t0.ue_position) < 1.0
    with pytest.raises(irslc.InvalidInputError, match="smoothing"):
        locate(s0, e0, smoothing=True)  # Algorithm 1 has no smoothing
    with pytest.raises(irslc.InvalidInputError, match="smoothing"):
        locate(s2, e2, method="music", smoothing=False)  # 3 coherent paths, one array
    assert np.isfinite(locate(s2, e2, method="music", smoothing=True).position).all()

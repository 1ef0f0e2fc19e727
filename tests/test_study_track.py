"""Track studies (``kind = "track"``, docs/model.md §9, *track studies*): a UE's rows are those of
``irslc.track`` on its own stream, whatever the chunking or the executor; resume; the summary
recomputed from the table; bad study files name the key (tests/test_study.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")
distributed = pytest.importorskip("distributed")

import irslc  # noqa: E402
from irslc.experiments.tracking import nees_interval  # noqa: E402
from irslc.study import TIMING_COLUMNS, Study, StudyError, StudyInterrupted, trial_rng  # noqa: E402

# Small frames (4 receive antennas, one building) so that a UE's loop takes a fraction of a second.
SCENARIO = {"n_rx": 4, "n_scatterers": 1}


def track_study(*, trials=3, frames=6, chunk=2, seed=5, grid=None, **plan) -> dict:
    study = {"kind": "track", "trials": trials, "frames": frames, "chunk": chunk, "seed": seed}
    return {"study": study | plan, "scenario": dict(SCENARIO),
            "grid": {"n_tx": [4, 6]} if grid is None else grid}  # fmt: skip


def rows(df):
    return df.drop(columns=["point", *TIMING_COLUMNS]).reset_index(drop=True)


def test_a_ues_rows_are_the_closed_loop_on_its_own_stream(tmp_path):
    st = Study.from_dict(track_study())
    df = st.run(tmp_path / "out", quiet=True)
    assert len(df) == 2 * 3 * 6  # points × UEs × frames
    key = list(zip(df["point"], df["trial"], df["frame"], strict=True))
    assert key == sorted(key) and len(set(key)) == len(key)
    np.testing.assert_allclose(
        df["position_error"], np.hypot(df["x_est"] - df["x_true"], df["y_est"] - df["y_true"]),
        rtol=1e-12, atol=1e-15,
    )  # fmt: skip
    # UE 2 of the n_tx = 6 point, run by hand: its trajectory, then the loop, from trial_rng
    s = irslc.Scenario.paper().replace(**SCENARIO, n_tx=6)
    rng = trial_rng(5, {"n_tx": 6}, 2)
    tk = irslc.track(s, irslc.draw_trajectory(s, 6, rng), rng, confidence=0.95)
    got = df[(df.n_tx == 6) & (df.trial == 2)]
    np.testing.assert_array_equal(got["x_true"], tk.truth[:, 0])
    for col, want in [("position_error", tk.position_error), ("nees", tk.nees),
                      ("energy", tk.energy), ("energy_oracle", tk.energy_oracle),
                      ("margin", tk.margin), ("peb", tk.peb), ("sigma", tk.sigma)]:  # fmt: skip
        np.testing.assert_array_equal(got[col], want, err_msg=col)
    np.testing.assert_array_equal(got["fix_error"], tk.fix_error)
    assert list(got["delivered"]) == list(tk.delivered)
    assert list(got["mode"]) == list(tk.mode) and list(got["status"]) == list(tk.status)
    assert got["status"].iloc[0] == "init" and np.all(df["seconds"] > 0)

    # the summary, recomputed from the table
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["study"]["study"]["kind"] == "track" and len(summary["rows"]) == 2
    for r in summary["rows"]:
        d = df[df.n_tx == r["n_tx"]]
        assert r["ues"] == 3 and r["count"] == 18
        assert r["delivered"] == pytest.approx(d["delivered"].mean())
        assert r["nees_mean"] == pytest.approx(d["nees"].mean())
        assert r["nees_interval_95"] == pytest.approx(list(nees_interval(18)))
        assert r["rmse_tracked_m"] == pytest.approx(np.sqrt(np.mean(d["position_error"] ** 2)))
        assert r["rmse_single_frame_m"] == pytest.approx(np.sqrt(np.nanmean(d["fix_error"] ** 2)))
        assert r["cold_fraction"] == pytest.approx(np.mean(d["mode"] != "warm"))
        over = d["energy"] / d["energy_oracle"] - 1
        assert r["median_overhead"] == pytest.approx(np.median(over[np.isfinite(over)]))
    md = (tmp_path / "out" / "summary.md").read_text()
    assert md.count("\n| ") == 1 + 2 and "confidence 0.95" in md
    assert (tmp_path / "out" / "study.png").stat().st_size > 1000


def test_rows_do_not_depend_on_chunking_or_executor_and_resume(tmp_path):
    ref = rows(Study.from_dict(track_study(chunk=1)).run(tmp_path / "one", quiet=True))
    st = Study.from_dict(track_study(chunk=2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            pd.testing.assert_frame_equal(ref, rows(st.run(tmp_path / "dask", client, quiet=True)))

    # Ctrl-C after the first chunk keeps it; the rerun computes only the rest
    def stop(done: int, total: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(StudyInterrupted) as e:
        st.run(tmp_path / "resumed", quiet=True, on_chunk=stop)
    assert e.value.done == 1 and e.value.total == 4
    df = st.run(tmp_path / "resumed", quiet=True)
    assert df.attrs["reused"] == 1 and df.attrs["computed"] == 3
    pd.testing.assert_frame_equal(ref, rows(df))
    # another planner is another study: refused in the same folder
    with pytest.raises(StudyError, match="different study"):
        Study.from_dict(track_study(chunk=2, confidence=0.9)).run(tmp_path / "resumed", quiet=True)


def test_a_fixed_margin_and_no_grid(tmp_path):
    st = Study.from_dict(track_study(trials=2, frames=5, grid={}, margin=0.01))
    assert st.margin == 0.01 and st.confidence is None
    df = st.run(tmp_path / "out", quiet=True)
    assert len(df) == 10
    planned = np.isfinite(df["energy"]) & (df["energy"] > 0)
    np.testing.assert_array_equal(df["margin"][planned], 0.01)
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "fixed margin 0.01" in md
    assert (tmp_path / "out" / "study.png").stat().st_size > 1000


def test_the_frames_kind_is_unchanged_by_the_track_keys():
    """A study without ``kind`` is the frames study it was: its fingerprint (the resume key of
    existing folders) keeps the keys it had."""
    st = Study.from_dict({"study": {"trials": 2}})
    assert st.kind == "frames" and st.frames == 1
    assert set(st.source["study"]) == {"trials", "chunk", "seed", "methods", "allocate"}
    assert Study.from_dict({"study": {"trials": 2, "kind": "frames"}}) == st


def test_the_frame_cap_counts_every_tracked_frame():
    with pytest.raises(StudyError, match="exceed"):
        Study.from_dict({"study": {"kind": "track", "trials": 10**6, "frames": 2000}})
    # exactly at the cap
    assert (
        Study.from_dict({"study": {"kind": "track", "trials": 10**5, "frames": 10**4}}).frames
        == 10**4
    )


@pytest.mark.parametrize("name", ["study.toml", "track_study.toml"])
def test_the_example_study_files_are_valid(name):
    path = Path(__file__).parent.parent / "examples" / name
    st = Study.from_toml(path)
    assert st.kind == ("track" if name.startswith("track") else "frames")
    assert len(st.points()) > 1


def test_the_tracker_settings_are_part_of_the_study_and_reach_the_chunk(tmp_path, monkeypatch):
    """The tracker's module settings (docs/model.md §9): recorded in the study, so a folder run
    under other settings is refused on resume, and applied in the chunk, so a Dask worker (whose
    module has the defaults) runs what the client asked for; restored after the chunk."""
    import irslc.tracking as tracking
    from irslc.study import run_chunk

    st = Study.from_dict(track_study(trials=1, frames=4, grid={}))
    assert st.source["study"]["tracker"] == tracking.tracker_settings()
    assert st.source["study"]["tracker"]["Q_SCALE"] == tracking.Q_SCALE
    st.run(tmp_path / "out", quiet=True)
    monkeypatch.setattr(tracking, "Q_SCALE", 4.0)
    other = Study.from_dict(track_study(trials=1, frames=4, grid={}))
    assert other.fingerprint != st.fingerprint
    with pytest.raises(StudyError, match="different study"):
        other.run(tmp_path / "out", quiet=True)
    # the chunk runs under the task's settings, not the module's, and leaves the module alone
    task = other.task(0, 0, 1)
    assert task["tracker"]["Q_SCALE"] == 4.0
    want = run_chunk(task)
    monkeypatch.setattr(tracking, "Q_SCALE", 1.0)
    got = run_chunk(task)
    assert tracking.Q_SCALE == 1.0
    for k in ("nees", "position_error", "energy"):
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    mine = run_chunk(st.task(0, 0, 1))
    assert not np.array_equal(mine["nees"][1:], want["nees"][1:])  # the setting matters
    bad = dict(task, tracker={**task["tracker"], "NO_SUCH_SETTING": 1})
    with pytest.raises(StudyError, match="NO_SUCH_SETTING"):
        run_chunk(bad)


def test_a_confidence_the_planner_cannot_draw_for_is_refused():
    """c / (1 - c) posterior samples per frame: beyond 1 - 1e-6 (a million) the study, track,
    plan_robust and plan_allocation refuse it with the argument's name (not a MemoryError from
    deep inside; found by review: 1 - 2**-53 asked for 128 PiB)."""
    bad = 1.0 - 2.0**-53
    with pytest.raises(StudyError, match="study.confidence.*1 - 1e-6"):
        Study.from_dict(track_study(confidence=bad))
    assert Study.from_dict(track_study(confidence=1 - 1e-6)).confidence == 1 - 1e-6
    s = irslc.Scenario.paper().replace(**SCENARIO)
    traj = irslc.draw_trajectory(s, 2, 1)
    with pytest.raises(irslc.InvalidInputError, match="^confidence: must be at most"):
        irslc.track(s, traj, 1, confidence=bad)
    with pytest.raises(irslc.InvalidInputError, match=r"^extra_confidences\[1\]: must be at most"):
        irslc.track(s, traj, 1, extra_confidences=[0.9, 0.99999999])
    t = traj.trials[0]
    with pytest.raises(irslc.InvalidInputError, match="^confidence: must be at most"):
        irslc.tracking.plan_robust(s, t, t.ue_position, np.eye(2) * 1e-4, confidence=bad)
    with pytest.raises(irslc.InvalidInputError, match="^confidence: must be at most"):
        irslc.plan_allocation(s, t, t.ue_position, confidence=bad, covariance=np.eye(2) * 1e-4)


def test_one_ue_and_an_unservable_point_summarise_without_nan_text(tmp_path):
    """trials = 1 has no per-UE interval (None, as irslc track's summary); a point where no
    frame can be served has no delivery or overhead, shown as — in the Markdown, null in JSON."""
    st = Study.from_dict(track_study(trials=1, frames=3, grid={"p_max_w": [50.0, 1e-9]}))
    st.run(tmp_path / "out", quiet=True)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert all(r["nees_ue_interval_95"] is None for r in summary["rows"])
    dead = summary["rows"][1]
    assert dead["delivered_where_oracle_feasible"] is None and dead["median_overhead"] is None
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "nan" not in md and "| — |" in md

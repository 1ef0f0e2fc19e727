"""Monte Carlo studies (issue 12; docs/model.md §9): determinism across executors, resume after
kill -9 and Ctrl-C, a changed study refused, bad study files as one-line errors (exit 2)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")
distributed = pytest.importorskip("distributed")

from irslc.cli import main  # noqa: E402
from irslc.study import TIMING_COLUMNS, Study, StudyError  # noqa: E402

# Small frames (4 + 4 antennas, one building) so that a chunk takes a fraction of a second.
BASE = """
[scenario]
n_rx = 4
n_scatterers = 1
"""


def study_file(tmp: Path, name: str = "s.toml", *, trials=6, chunk=2, seed=11,
               methods='["proposed", "music"]', grid="n_tx = [4, 6]", extra="") -> Path:  # fmt: skip
    p = tmp / name
    p.write_text(
        f"[study]\ntrials = {trials}\nchunk = {chunk}\nseed = {seed}\nmethods = {methods}\n"
        f"{extra}\n{BASE}\n[grid]\n{grid}\n",
        encoding="utf-8",
    )
    return p


def rows(out: Path):
    return pd.read_parquet(out / "results.parquet").drop(columns=list(TIMING_COLUMNS))


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "irslc.cli", "study", *args],
        capture_output=True, text=True, timeout=timeout, env=os.environ.copy(),
    )  # fmt: skip


def test_table_columns_summary_and_figure(tmp_path):
    s = Study.from_toml(study_file(tmp_path))
    df = s.run(tmp_path / "out", quiet=True)
    out = tmp_path / "out"
    assert len(df) == 2 * 6 * 2  # points × trials × methods
    for c in ("n_tx", "trial", "method", "x_true", "y_true", "x_est", "y_est", "speed_true",
              "speed_est", "position_error", "peb", "converged", "energy", "feasible",
              "seconds"):  # fmt: skip
        assert c in df.columns, c
    assert set(df["n_tx"]) == {4, 6} and set(df["method"]) == {"proposed", "music"}
    truth = np.hypot(df["x_est"] - df["x_true"], df["y_est"] - df["y_true"])
    np.testing.assert_allclose(df["position_error"], truth, rtol=1e-12)
    assert np.all(df["peb"] > 0) and np.all(df["seconds"] > 0)
    assert df.equals(pd.read_parquet(out / "results.parquet"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["version"] and summary["study"]["grid"] == {"n_tx": [4, 6]}
    assert len(summary["rows"]) == 4 and all(r["count"] == 6 for r in summary["rows"])
    med = df[(df.n_tx == 4) & (df.method == "music")]["position_error"].median()
    row = next(r for r in summary["rows"] if r["n_tx"] == 4 and r["method"] == "music")
    assert row["median_error_m"] == pytest.approx(med)
    assert (out / "summary.md").read_text().count("\n| ") == 1 + 4  # header + rows
    assert (out / "study.png").stat().st_size > 1000
    assert df.attrs["computed"] == 6 and df.attrs["reused"] == 0
    # one row per (grid point, trial, method), in that order
    key = list(
        zip(df["point"], df["trial"], df["method"].map(["proposed", "music"].index), strict=True)
    )
    assert key == sorted(key) and len(set(key)) == len(key)


def test_rows_do_not_depend_on_chunking_or_other_points(tmp_path):
    a = Study.from_toml(study_file(tmp_path, "a.toml", chunk=2)).run(tmp_path / "a", quiet=True)
    b = Study.from_toml(study_file(tmp_path, "b.toml", chunk=4, grid="n_tx = [6, 4, 5]")).run(
        tmp_path / "b", quiet=True
    )
    cols = [c for c in a.columns if c not in ("point", *TIMING_COLUMNS)]
    for n_tx in (4, 6):
        ra = a[a.n_tx == n_tx][cols].reset_index(drop=True)
        rb = b[b.n_tx == n_tx][cols].reset_index(drop=True)
        pd.testing.assert_frame_equal(ra, rb)
    # and a different seed gives different frames
    c = Study.from_toml(study_file(tmp_path, "c.toml", seed=12)).run(tmp_path / "c", quiet=True)
    assert not np.array_equal(c["x_true"], a["x_true"])


def test_identical_rows_serial_workers_and_scheduler(tmp_path):
    f = study_file(tmp_path)
    Study.from_toml(f).run(tmp_path / "serial", quiet=True)
    r = cli(str(f), "--out", str(tmp_path / "workers"), "--workers", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c:
        r = cli(str(f), "--out", str(tmp_path / "sched"), "--scheduler", c.scheduler_address,
                "--quiet")  # fmt: skip
        assert r.returncode == 0, r.stderr
        # the work reached the cluster's workers
        with distributed.Client(c.scheduler_address) as client:
            assert len(client.scheduler_info()["workers"]) == 2
    ref = rows(tmp_path / "serial")
    pd.testing.assert_frame_equal(ref, rows(tmp_path / "workers"))
    pd.testing.assert_frame_equal(ref, rows(tmp_path / "sched"))


def _wait_for_chunks(out: Path, n: int, proc, limit: float = 240) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        m = out / "manifest.json"
        if m.exists():
            try:
                done = len(json.loads(m.read_text())["chunks"])
            except (ValueError, KeyError):
                done = 0
            if done >= n:
                return done
        if proc.poll() is not None:
            pytest.fail(f"the study ended before {n} chunks: {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail("no progress")


def _started(tmp_path: Path, name: str, chunks: int):
    """A 20-chunk study running in a subprocess, once ``chunks`` chunks are finished."""
    f = study_file(tmp_path, trials=20, chunk=1, methods='["music"]', grid="n_tx = [4]")
    out = tmp_path / name
    proc = subprocess.Popen(
        [sys.executable, "-m", "irslc.cli", "study", str(f), "--out", str(out), "--quiet"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    _wait_for_chunks(out, chunks, proc)
    return f, out, proc


def test_kill_9_then_resume_recomputes_only_missing_chunks(tmp_path):
    f, out, proc = _started(tmp_path, "killed", 3)
    proc.kill()
    proc.wait()
    full = Study.from_toml(f).run(tmp_path / "ref", quiet=True)
    kept = len(list((out / "parts").glob("*.parquet")))
    assert 3 <= kept < 20, kept
    assert not (out / "results.parquet").exists()
    r = cli(str(f), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert f"reusing {kept} of 20 finished chunks" in r.stdout
    assert f"{20 - kept} chunks computed, {kept} reused" in r.stdout
    pd.testing.assert_frame_equal(rows(out), full.drop(columns=list(TIMING_COLUMNS)))


def test_ctrl_c_stops_cleanly_and_keeps_chunks(tmp_path):
    f, out, proc = _started(tmp_path, "int", 2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err
    kept = len(list((out / "parts").glob("*.parquet")))
    assert kept >= 2
    r = cli(str(f), "--out", str(out))
    assert r.returncode == 0 and f"reusing {kept} of 20" in r.stdout


def test_a_changed_study_in_the_same_folder_is_refused(tmp_path):
    f = study_file(tmp_path, trials=2, grid="n_tx = [4]")
    Study.from_toml(f).run(tmp_path / "out", quiet=True)
    g = study_file(tmp_path, "g.toml", trials=3, grid="n_tx = [4]")
    with pytest.raises(StudyError, match="different study"):
        Study.from_toml(g).run(tmp_path / "out", quiet=True)


BAD = {
    "unknown study key": ("[study]\ntrials = 2\nframe = 3\n", "frame"),
    "unknown table": ("[study]\ntrials = 2\n[grids]\nn_tx = [4]\n", "grids"),
    "missing trials": ("[study]\nseed = 1\n", "trials"),
    "trials zero": ("[study]\ntrials = 0\n", "study.trials"),
    "trials not an int": ("[study]\ntrials = 2.5\n", "study.trials"),
    "chunk zero": ("[study]\ntrials = 2\nchunk = 0\n", "study.chunk"),
    "negative seed": ("[study]\ntrials = 2\nseed = -1\n", "study.seed"),
    "unknown method": ('[study]\ntrials = 2\nmethods = ["capon"]\n', "capon"),
    "no methods": ("[study]\ntrials = 2\nmethods = []\n", "study.methods"),
    "allocate not bool": ('[study]\ntrials = 2\nallocate = "yes"\n', "study.allocate"),
    "empty grid axis": ("[study]\ntrials = 2\n[grid]\nn_tx = []\n", "grid.n_tx"),
    "grid value not a list": ("[study]\ntrials = 2\n[grid]\nn_tx = 4\n", "grid.n_tx"),
    "grid over a non-field": ("[study]\ntrials = 2\n[grid]\nantennas = [4]\n", "grid.antennas"),
    "grid over a vector field": (
        "[study]\ntrials = 2\n[grid]\nbs_position_m = [[0.0, 0.0]]\n",
        "grid.bs_position_m",
    ),
    "bad grid value": ("[study]\ntrials = 2\n[grid]\nn_tx = [4, -1]\n", "grid.n_tx"),
    "repeated grid value": ("[study]\ntrials = 2\n[grid]\nn_tx = [4, 4]\n", "grid.n_tx"),
    "bad scenario value": ("[study]\ntrials = 2\n[scenario]\nn_rx = 0\n", "n_rx"),
    "unknown scenario key": ("[study]\ntrials = 2\n[scenario]\nantennas = 4\n", "antennas"),
    "missing scenario config": ('[study]\ntrials = 2\n[scenario]\nconfig = "nope.toml"\n', "nope"),
    "not TOML": ("[study\ntrials = 2\n", "not valid TOML"),
    # track studies (kind = "track", tests/test_study_track.py)
    "unknown kind": ('[study]\ntrials = 2\nkind = "tracks"\n', "study.kind"),
    "frames in a frames study": ("[study]\ntrials = 2\nframes = 3\n", "study.frames"),
    "confidence in a frames study": ("[study]\ntrials = 2\nconfidence = 0.9\n", "study.confidence"),
    "methods in a track study": (
        '[study]\ntrials = 2\nkind = "track"\nmethods = ["music"]\n',
        "study.methods",
    ),
    "allocate in a track study": (
        '[study]\ntrials = 2\nkind = "track"\nallocate = true\n',
        "study.allocate",
    ),
    "frames zero": ('[study]\ntrials = 2\nkind = "track"\nframes = 0\n', "study.frames"),
    "frames not an int": ('[study]\ntrials = 2\nkind = "track"\nframes = 2.5\n', "study.frames"),
    "confidence 1": ('[study]\ntrials = 2\nkind = "track"\nconfidence = 1.0\n', "study.confidence"),
    "confidence a string": (
        '[study]\ntrials = 2\nkind = "track"\nconfidence = "high"\n',
        "study.confidence",
    ),
    "confidence a bool": (
        '[study]\ntrials = 2\nkind = "track"\nconfidence = true\n',
        "study.confidence",
    ),
    "negative margin": ('[study]\ntrials = 2\nkind = "track"\nmargin = -0.01\n', "study.margin"),
    "both planners": (
        '[study]\ntrials = 2\nkind = "track"\nconfidence = 0.9\nmargin = 0.01\n',
        "study.margin",
    ),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_study_file_is_one_line_exit_2(tmp_path, capsys, kind):
    text, named = BAD[kind]
    f = tmp_path / "bad.toml"
    f.write_text(text, encoding="utf-8")
    rc = main(["study", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("irslc: error: "), err
    assert named in lines[0] and str(f) in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, named",
    [
        (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
        (["--workers", "0"], "--workers"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "--workers"),
    ],
)
def test_bad_executor_is_one_line_exit_2(tmp_path, args, named):
    f = study_file(tmp_path, trials=1, grid="n_tx = [4]")
    r = cli(str(f), "--out", str(tmp_path / "out"), *args, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in r.stderr


def test_missing_study_file(tmp_path, capsys):
    assert main(["study", str(tmp_path / "none.toml")]) == 2
    assert "none.toml" in capsys.readouterr().err

"""The command line as a user meets it (issue 13 item 6): files written 0644 whatever the
umask, ``--clean`` and the stale-file warning, errors that name the file and the flag, tqdm only
on a terminal unless ``--progress``, Ctrl-C in ``reproduce`` as one line and exit 130."""

from __future__ import annotations

import csv
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from irslc.cli import main


def irslc(*args: str, umask: int | None = None, timeout: float = 300):
    """``python -m irslc ARGS`` with stderr a pipe (not a terminal), optionally under a umask."""

    def pre() -> None:
        if umask is not None:
            os.umask(umask)

    return subprocess.run(
        [sys.executable, "-m", "irslc", *args],
        capture_output=True, text=True, timeout=timeout, preexec_fn=pre,
    )  # fmt: skip


def modes(folder: Path) -> dict[str, int]:
    return {
        str(p.relative_to(folder)): stat.S_IMODE(p.stat().st_mode)
        for p in folder.rglob("*")
        if p.is_file()
    }


def test_reproduce_files_are_0644_whatever_the_umask(tmp_path):
    out = tmp_path / "figs"
    r = irslc("reproduce", "--only", "fig2,fig4", "--trials", "2", "--out", str(out), "--quiet",
              umask=0o077)  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = modes(out)
    assert {"fig2.png", "fig2.csv", "fig4.png", "summary.json", "summary.md"} <= set(m)
    assert all(v == 0o644 for v in m.values()), {k: oct(v) for k, v in m.items()}


def test_study_parts_and_summaries_are_0644(tmp_path):
    pytest.importorskip("pyarrow")
    pytest.importorskip("pandas")
    f = tmp_path / "s.toml"
    f.write_text("[study]\ntrials = 2\nchunk = 1\nmethods = ['music']\n[scenario]\nn_tx = 4\n"
                 "n_rx = 4\nn_scatterers = 1\n[grid]\nn_scatterers = [1]\n")  # fmt: skip
    out = tmp_path / "study"
    r = irslc("study", str(f), "--out", str(out), "--quiet", umask=0o077)
    assert r.returncode == 0, r.stderr
    m = modes(out)
    assert {"manifest.json", "results.parquet", "summary.json", "summary.md", "study.png"} <= set(m)
    assert sum(k.startswith("parts/") for k in m) == 2
    assert all(v == 0o644 for v in m.values()), {k: oct(v) for k, v in m.items()}


def test_stale_files_warned_about_then_cleaned(tmp_path):
    out = tmp_path / "figs"
    base = ["reproduce", "--trials", "2", "--out", str(out), "--quiet"]
    assert irslc(*base, "--only", "fig2,fig4").returncode == 0
    (out / "notes.txt").write_text("mine")
    r = irslc(*base, "--only", "fig2")
    assert r.returncode == 0, r.stderr
    warning = r.stderr.strip().splitlines()
    assert len(warning) == 1 and "warning: 2 file(s)" in warning[0], r.stderr
    assert "fig4.csv" in warning[0] and "fig4.png" in warning[0] and "--clean" in warning[0]
    assert "notes.txt" not in warning[0]
    r = irslc(*base, "--only", "fig2", "--clean")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "fig2.csv", "fig2.png", "notes.txt", "summary.json", "summary.md",
    ]  # fmt: skip


def test_clean_is_refused_arguments_before_deleting(tmp_path):
    out = tmp_path / "figs"
    assert main(["reproduce", "--only", "fig4", "--trials", "1", "--out", str(out), "--quiet"]) == 0
    assert main(["reproduce", "--trials", "0", "--out", str(out), "--quiet", "--clean"]) == 2
    assert (out / "fig4.png").exists()


def test_track_clean_and_warning(tmp_path):
    out = tmp_path / "trk"
    base = ["track", "--ues", "1", "--frames", "2", "--out", str(out), "--quiet"]
    assert irslc(*base, "--format", "svg").returncode == 0
    r = irslc(*base)
    assert r.returncode == 0 and "track.svg" in r.stderr and "warning" in r.stderr, r.stderr
    r = irslc(*base, "--clean")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert not (out / "track.svg").exists() and (out / "track.png").exists()


@pytest.mark.parametrize(
    "args,flag",
    [
        (["reproduce", "--seed", "-1"], "--seed"),
        (["reproduce", "--trials", "0"], "--trials"),
        (["reproduce", "--only", "fig9"], "--only"),
        (["reproduce", "--out", "/proc/irslc-cannot-write-here"], "--out"),
        (["track", "--seed", "-1"], "--seed"),
        (["track", "--ues", "0"], "--ues"),
        (["simulate", "--seed", "-1"], "--seed"),
    ],
)
def test_errors_name_the_flag(args, flag):
    r = irslc(*args, *(["--quiet"] if args[0] != "simulate" else []))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"irslc: error: {flag}:"), r.stderr


@pytest.mark.parametrize("command", ["reproduce", "track", "simulate", "study"])
def test_a_toml_syntax_error_names_the_file(tmp_path, command):
    bad = tmp_path / "broken.toml"
    bad.write_text("[study]\ntrials = \n")
    args = [command, str(bad)] if command == "study" else [command, "--config", str(bad)]
    r = irslc(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "TOML" in lines[0], r.stderr
    assert "line 2" in lines[0]


def test_no_progress_bars_in_a_pipe_unless_asked(tmp_path):
    base = ["reproduce", "--only", "fig2", "--trials", "2", "--out", str(tmp_path / "f")]
    r = irslc(*base)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert "written to" in r.stdout  # the closing message is not a progress bar
    r = irslc(*base, "--progress")
    assert r.returncode == 0, r.stderr
    assert "fig2 locate" in r.stderr and "it/s" in r.stderr  # (text mode reads "\r" as "\n")


def test_version(capsys):
    import irslc as pkg

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"irslc {pkg.__version__}"


def test_ctrl_c_in_reproduce_is_one_line_exit_130_and_leaves_complete_files(tmp_path):
    out = tmp_path / "figs"
    p = subprocess.Popen(
        [sys.executable, "-m", "irslc", "reproduce", "--only", "fig2,fig3", "--trials", "60",
         "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while not (out / "fig2.png").exists():
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "fig2 never finished"
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["irslc: interrupted"], err
    with open(out / "fig2.csv", newline="") as fh:
        assert len(list(csv.reader(fh))) == 61
    assert not (out / "fig3.png").exists() and not list(out.glob(".*.tmp"))


def test_simulate_into_a_closed_pipe_exits_quietly():
    # `irslc simulate | head -0`: the reader leaves before the first line is written (the read
    # end is closed before the interpreter has even started). A Unix filter then dies of
    # SIGPIPE without a word; irslc exits 141 (128 + SIGPIPE) with nothing on stderr.
    p = subprocess.Popen([sys.executable, "-m", "irslc", "simulate"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)  # fmt: skip
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 128 + signal.SIGPIPE, err
    assert err == ""

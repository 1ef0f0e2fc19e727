"""``irslc reproduce``: a tiny run writes every file; the summary is recomputed from the CSVs;
bad arguments exit with code 2 and a one-line message."""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from irslc.cli import main

COLUMNS = {
    "fig2": ["frame", "aoa_true_deg", "aoa_est_deg", "position_error_m"],
    "fig3": ["n_tx", "n_rx", "method", "trial", "error_m"],
    "fig4": ["eta", "n_com", "n_rad"],
    "fig5": ["eta", "p_com_w", "p_rad_w", "total_w", "feasible"],
    "fig6": ["subcarrier", "is_com", "p_rad_w", "p_com_w"],
    "fig7": ["ue", "feasible", "alg4_total_w", "raca1_total_w", "raca2_median_w",
             "raca3_median_w", "raca2_infeasible_share", "raca3_infeasible_share",
             "dual_lower_w", "delivered_on_true_gains"],
}  # fmt: skip


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    assert main(["reproduce", "--out", str(out), "--trials", "4", "--seed", "3", "--quiet"]) == 0
    return out


def test_every_file_and_csv_columns(run):
    for fig, cols in COLUMNS.items():
        assert (run / f"{fig}.png").stat().st_size > 1000
        header, rows = _read(run / f"{fig}.csv")
        assert header == cols
        assert rows
    assert (run / "summary.md").read_text().startswith("# irslc reproduce")
    assert not [p for p in os.listdir(run) if p.endswith(".tmp")]


def test_summary_recomputed_from_csvs(run):
    summary = json.loads((run / "summary.json").read_text())
    _, rows = _read(run / "fig3.csv")
    for n_ant in (4, 8):
        key = f"{2 * n_ant}_antennas"
        for method in ("proposed", "music", "esprit"):
            err = [float(r[4]) for r in rows if r[0] == str(n_ant) and r[2] == method]
            assert summary["fig3"][key][method]["median_error_m"] == pytest.approx(np.median(err))
            assert summary["fig3"][key][method]["p90_error_m"] == pytest.approx(
                np.percentile(err, 90)
            )
        peb = [float(r[4]) for r in rows if r[0] == str(n_ant) and r[2] == "peb"]
        assert summary["fig3"][key]["median_peb_m"] == pytest.approx(np.median(peb))
    _, rows = _read(run / "fig2.csv")
    dev = np.abs([float(r[2]) - float(r[1]) for r in rows])
    assert summary["fig2"]["aoa_error_deg_median"] == pytest.approx(np.median(dev))
    _, rows = _read(run / "fig5.csv")
    tot = np.array([float(r[3]) for r in rows])
    # The plan is the exact sweep over every split; the CSV is the curve on the η grid, which
    # only samples the splits, so the exact optimum is at or below the curve's minimum.
    assert summary["one_ue"]["total_w"] <= np.nanmin(tot) * (1 + 1e-12)
    lo, hi = summary["one_ue"]["eta_star_interval"]
    assert lo <= summary["one_ue"]["eta_star"] <= hi
    _, rows = _read(run / "fig7.csv")
    ok = [r for r in rows if r[1] == "True"]
    assert summary["fig7"]["feasible_share"] == pytest.approx(len(ok) / len(rows))
    assert summary["fig7"]["median_dual_lower_w"] == pytest.approx(
        np.median([float(r[8]) for r in ok])
    )


def test_same_seed_identical_csvs(run, tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--trials", "4", "--seed", "3", "--quiet",
                 "--only", "fig2,fig4,fig7"]) == 0  # fmt: skip
    for fig in ("fig2", "fig4", "fig7"):
        assert (tmp_path / f"{fig}.csv").read_bytes() == (run / f"{fig}.csv").read_bytes()


@pytest.mark.parametrize(
    "args",
    [
        ["--only", "fig9"],
        ["--trials", "-3"],
        ["--trials", "0"],
        ["--out", "/proc/irslc-cannot-write-here"],
        ["--format", "bmp"],
        ["--config", "/nonexistent/scenario.toml"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(args):
    p = subprocess.run(
        [sys.executable, "-m", "irslc", "reproduce", "--quiet", *args],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert p.stderr.startswith("irslc")

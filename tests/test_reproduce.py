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
    "fig5": ["eta", "p_com_w", "p_rad_w", "total_w", "feasible", "shortfall_bits"],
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


def test_summary_records_version_and_scenario_and_rounds_with_units(run):
    """Issue 13 item 7: summary.json names the version and every scenario field; summary.md
    prints rounded numbers with units (no raw floats, no bare ``delivered_rate``)."""
    import re

    import irslc

    summary = json.loads((run / "summary.json").read_text())
    assert summary["version"] == irslc.__version__
    assert summary["scenario_name"] == "paper"
    assert summary["scenario"] == json.loads(json.dumps(irslc.Scenario.paper().as_dict()))
    md = (run / "summary.md").read_text()
    assert f"irslc {irslc.__version__}; scenario paper" in md
    assert not re.findall(r"\d\.\d{5,}", md), re.findall(r"\d\.\d{5,}", md)
    assert "delivered_rate" not in md and "_w:" not in md
    assert re.search(r"rate \d+\.\d\d bits", md) and re.search(r"total \d+\.\d W", md)
    over = summary["fig7"]["median_excess_over_alg4"]
    assert set(over) == {"RACA1", "RACA2", "RACA3"} and min(over.values()) > -1e-9


def test_fig5_shortfall_column_marks_the_infeasible_etas(run):
    header, rows = _read(run / "fig5.csv")
    feasible = np.array([r[4] == "True" for r in rows])
    short = np.array([float(r[5]) for r in rows])
    assert (~feasible).any()
    assert np.all(short[feasible] == 0) and np.all(short[~feasible] > 0)
    # an infeasible η has the power of its unmet subset undefined (NaN)
    p = np.array([[float(r[1]), float(r[2])] for r in rows])
    assert np.all(np.isnan(p[~feasible]).any(axis=1)) and not np.isnan(p[feasible]).any()


def test_figure_text_uses_mathtext_for_subscripts(tmp_path, monkeypatch):
    """Issue 13 item 7: no literal ``N_T + N_R`` or ``P_com``: every ``_`` in a title, label or
    legend of Figs. 2-7 is inside ``$...$``."""
    import irslc.experiments.allocation as alloc
    import irslc.experiments.sensing as sens
    from irslc.experiments import reproduce

    texts: list[str] = []

    def grab(fig, path):
        for ax in fig.axes:
            texts.extend([ax.get_title(), ax.get_xlabel(), ax.get_ylabel()])
            leg = ax.get_legend()
            texts.extend(t.get_text() for t in (leg.get_texts() if leg else []))
        texts.extend(t.get_text() for t in fig.texts)
        path.write_bytes(b"")

    monkeypatch.setattr(sens, "save_figure", grab)
    monkeypatch.setattr(alloc, "save_figure", grab)
    reproduce(tmp_path, trials=2, seed=1, quiet=True, only=("fig2", "fig3", "fig4", "fig5",
                                                             "fig6", "fig7"))  # fmt: skip
    assert any("$N_T + N_R = 8$" in t for t in texts), texts
    for t in texts:
        outside = "".join(t.split("$")[0::2])
        assert "_" not in outside and "\\" not in outside, t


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

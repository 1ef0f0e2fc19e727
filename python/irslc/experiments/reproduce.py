"""``irslc reproduce``: the paper's Figures 2–7 from the built-in defaults, with their data."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from irslc._core import InvalidInputError, __version__
from irslc._util import (
    check_bool,
    check_choice,
    check_int,
    check_list,
    check_path,
    require,
)
from irslc.experiments import allocation, sensing
from irslc.experiments.common import atomic_write_bytes, remove_outputs, show_progress, write_json
from irslc.scenario import Scenario

FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8")
#: Fig. 8 (beyond the paper): moving UEs per 100 trials, and frames per UE.
FIG8_UES_PER_100, FIG8_FRAMES = 5, 40
FORMATS = ("png", "pdf", "svg")
#: Glob patterns of the files :func:`reproduce` writes (what ``clean=True`` may delete).
OUTPUTS = tuple(f"fig[0-9]*.{ext}" for ext in (*FORMATS, "csv")) + ("summary.json", "summary.md")


def _scenario_name(s: Scenario) -> str:
    """``paper`` for the built-in preset, else ``custom (n_tx = 4, ...)`` listing what differs."""
    base = Scenario.paper().as_dict()
    diff = [f"{k} = {v}" for k, v in s.as_dict().items() if base.get(k) != v]
    return "paper" if not diff else f"custom ({', '.join(diff)})"


def _rngs(seed: int) -> dict[str, np.random.Generator]:
    """One independent stream per figure (figs 4–6 share one UE), so ``--only`` does not change
    the numbers of the figures it keeps."""
    streams = np.random.SeedSequence(seed).spawn(5)
    return {"fig2": np.random.default_rng(streams[0]), "fig3": np.random.default_rng(streams[1]),
            "ue": np.random.default_rng(streams[2]), "fig7": np.random.default_rng(streams[3]),
            "fig8": np.random.default_rng(streams[4])}  # fmt: skip


def _one_ue_lines(ue: dict[str, Any], scenario: dict[str, Any]) -> list[str]:
    """The one-UE figures' numbers, rounded, with units (the exact values are in the JSON)."""
    out = [f"- infeasible UEs drawn and skipped before this one: {ue['skipped_infeasible_draws']}"]
    if "eta_star" in ue:
        lo, hi = ue["eta_star_interval"]
        out.append(f"- η* = {ue['eta_star']:.1f} (any η in [{lo:.1f}, {hi:.1f}] gives the same"
                   f" split): {ue['n_com_at_eta_star']} communication and"
                   f" {ue['n_rad_at_eta_star']} sensing subcarriers")  # fmt: skip
    if "total_w" in ue:
        out.append(f"- power at η*: total {ue['total_w']:.1f} W = communication"
                   f" {ue['p_com_w']:.2f} W + sensing {ue['p_rad_w']:.1f} W; the η grid is"
                   f" feasible at {ue['feasible_etas']} of {ue['etas']} points")  # fmt: skip
        c_min, i_min = scenario.get("c_min_bits"), scenario.get("i_min_bits")
        targets = f" (targets {c_min:g} and {i_min:g} bits)" if c_min and i_min else ""
        out.append(f"- delivered on the true gains: rate {ue['delivered_rate']:.2f} bits,"
                   f" sensing mutual information {ue['delivered_mutual_information']:.2f} bits"
                   f"{targets}; both met: {'yes' if ue['delivered_on_true_gains'] else 'no'}")  # fmt: skip
    if "max_p_rad_w" in ue:
        out.append(f"- largest power on one subcarrier: sensing {ue['max_p_rad_w']:.2f} W,"
                   f" communication {ue['max_p_com_w']:.2f} W")  # fmt: skip
    return out


def _relative(v: float) -> str:
    """A relative excess: in % from 0.1 %, in parts per million below."""
    return f"{100 * v:.2f} %" if abs(v) >= 1e-3 else f"{1e6 * v:.2g} ppm"


def _markdown(summary: dict[str, Any]) -> str:
    lines = [
        f"# irslc reproduce — summary (seed {summary['seed']}, {summary['trials']} trials)",
        "",
        f"irslc {summary['version']}; scenario {summary['scenario_name']} (every field in"
        " summary.json, `scenario`).",
        "",
    ]
    if "fig2" in summary:
        f = summary["fig2"]
        lines += ["## Fig. 2 — AoA at φ = 20°", "",
                  f"median |θ̂₀ − 20°| = {f['aoa_error_deg_median']:.4f}°, 90th percentile"
                  f" {f['aoa_error_deg_p90']:.4f}°, RMSE {f['aoa_rmse_deg']:.4f}° over {f['frames']} frames.", ""]  # fmt: skip
    if "fig3" in summary:
        lines += ["## Fig. 3 — location error", "",
                  "| N_T + N_R | method | median error (m) | 90th percentile (m) |", "|---|---|---|---|"]  # fmt: skip
        for key, d in summary["fig3"].items():
            for m in ("proposed", "music", "esprit"):
                lines.append(
                    f"| {key.split('_')[0]} | {m} | {d[m]['median_error_m']:.4f} | {d[m]['p90_error_m']:.4f} |"
                )
            lines.append(f"| {key.split('_')[0]} | PEB (bound) | {d['median_peb_m']:.4f} | |")
        lines.append("")
    ue = summary.get("one_ue")
    if ue:
        lines += ["## Figs. 4–6 — one UE (located by Algorithm 1, planned at the estimate)", ""]
        lines += _one_ue_lines(ue, summary.get("scenario", {}))
        lines.append("")
    if "fig7" in summary:
        f = summary["fig7"]
        lines += ["## Fig. 7 — total power over UEs", "",
                  f"feasible UEs {100 * f['feasible_share']:.1f} %; median total power: "
                  + ", ".join(f"{k} {v:.1f} W" for k, v in f["median_total_w"].items())
                  + f"; dual lower bound {f['median_dual_lower_w']:.1f} W; Algorithm 4 gap to the"
                  f" bound median {100 * f['alg4_gap_to_bound_median']:.2f} %, 90th percentile"
                  f" {100 * f['alg4_gap_to_bound_p90']:.2f} %; median excess over the bound: "
                  + ", ".join(f"{k} {100 * v:.2f} %" for k, v in f["median_excess_over_bound"].items())
                  + "; median excess over Algorithm 4: "
                  + ", ".join(f"{k} {_relative(v)}" for k, v in f.get("median_excess_over_alg4", {}).items())
                  + f"; plans delivered on the true gains: {100 * f['delivered_share']:.1f} %.", ""]  # fmt: skip
    if "fig8" in summary:
        f = summary["fig8"]
        p95, p99 = f["posterior"]["0.95"], f["posterior"]["0.99"]
        lines += ["## Fig. 8 — beyond the paper: moving UEs, tracked and served", "",
                  f"{f['ues']} UEs × {f['frames']} frames: delivered {100 * p95['delivered']:.1f} %"
                  f" at confidence 0.95 ({100 * p95['median_overhead']:.2f} % median energy over"
                  f" the oracle), {100 * p99['delivered']:.1f} % at 0.99"
                  f" ({100 * p99['median_overhead']:.2f} %); planning at the estimate delivers"
                  f" {100 * f['fixed_margin']['0']['delivered']:.1f} %; tracked RMSE"
                  f" {f['rmse_tracked_m']:.3f} m against {f['rmse_single_frame_m']:.3f} m single-frame;"
                  f" position NEES mean {f['nees_mean']:.2f} (χ²₂: 2).", ""]  # fmt: skip
    lines.append(f"Run time {summary['seconds']:.1f} s.")
    return "\n".join(lines) + "\n"


def reproduce(
    out: str | Path = "irslc-figures",
    *,
    trials: int = 100,
    seed: int = 0,
    scenario: Scenario | None = None,
    only: tuple[str, ...] = FIGURES,
    fmt: str = "png",
    quiet: bool = False,
    progress: bool | None = None,
    clean: bool = False,
) -> dict[str, Any]:
    """Regenerate the paper's Figures 2–7 (and Fig. 8, beyond the paper) into ``out``.

    Writes ``figN.<fmt>`` and ``figN.csv`` (the plotted data) for each figure, then
    ``summary.json`` and ``summary.md`` (docs/model.md §8 for the preset). Same arguments as
    ``irslc reproduce``.

    Parameters
    ----------
    out : str or os.PathLike
        Output folder, created if missing.
    trials : int
        Monte Carlo frames (Figs. 2–3) or UEs (Fig. 7) per figure; the paper uses 100. Fig. 8
        tracks ``max(2, round(5 trials / 100))`` UEs for 40 frames.
    seed : int
        Master seed (≥ 0); each figure has its own stream, so the same seed gives identical CSVs
        whatever ``only`` holds.
    scenario : Scenario or None
        The cell (default ``Scenario.paper()``).
    only : tuple of str
        A subset of ``FIGURES``.
    fmt : {"png", "pdf", "svg"}
        Image format.
    quiet : bool
        No progress bars.
    progress : bool or None
        Force the tqdm bars on or off; None (default): on when stderr is a terminal and not
        ``quiet``.
    clean : bool
        Delete this function's files of an earlier run in ``out`` (the names of ``OUTPUTS``:
        ``fig[0-9]*.png`` …, ``summary.*``) before writing, after the arguments are checked.

    Returns
    -------
    dict
        The summary written to ``summary.json``: per-figure statistics, ``seed``, ``trials``,
        ``figures``, ``seconds``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from irslc.experiments import reproduce
    >>> with tempfile.TemporaryDirectory() as out:
    ...     summary = reproduce(out, trials=3, only=("fig4",), quiet=True)
    ...     files = sorted(p.name for p in Path(out).iterdir())
    >>> files
    ['fig4.csv', 'fig4.png', 'summary.json', 'summary.md']
    >>> summary["figures"], summary["one_ue"]["n_com_at_eta_star"] > 0
    (['fig4'], True)
    """
    trials = check_int("trials", trials, low=1, high=10**9)
    seed = check_int("seed", seed)
    only = tuple(check_list("only", only, "figure names, e.g. ('fig2', 'fig3')"))
    bad = [f for f in only if f not in FIGURES]
    if bad or not only:
        raise InvalidInputError(
            f"only: unknown figure(s) {bad or list(only)}; valid: {', '.join(FIGURES)}"
        )
    fmt = check_choice("fmt", fmt, FORMATS)
    quiet = check_bool("quiet", quiet)
    if progress is not None:
        progress = check_bool("progress", progress)
    no_bars = not show_progress(quiet, progress)  # tqdm only on a terminal unless asked
    out = Path(check_path("out", out))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InvalidInputError(
            f"out: cannot create output directory {str(out)!r}: {e.strerror}"
        ) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InvalidInputError(f"out: output directory {str(out)!r} is not writable")
    if scenario is not None:
        require("scenario", scenario, Scenario, "an irslc.Scenario or None")
    s = Scenario.paper() if scenario is None else scenario
    if check_bool("clean", clean):
        remove_outputs(out, OUTPUTS)
    rngs = _rngs(seed)
    t0 = time.perf_counter()
    summary: dict[str, Any] = {"version": __version__, "seed": seed, "trials": trials,
                     "figures": list(only), "scenario_name": _scenario_name(s),
                     "scenario": s.as_dict()}  # fmt: skip
    if "fig2" in only:
        summary["fig2"] = sensing.fig2(s, rngs["fig2"], trials, out, fmt, no_bars)
    if "fig3" in only:
        summary["fig3"] = sensing.fig3(s, rngs["fig3"], trials, out, fmt, no_bars)
    if {"fig4", "fig5", "fig6"} & set(only):
        attempts, plan = allocation.one_ue(s, rngs["ue"], no_bars)
        ue: dict[str, Any] = {"skipped_infeasible_draws": attempts}
        sw = allocation.curve(s, plan)
        for name, fn in (
            ("fig4", allocation.fig4),
            ("fig5", allocation.fig5),
            ("fig6", allocation.fig6),
        ):
            if name in only:
                ue.update(fn(plan, sw, out, fmt))
        summary["one_ue"] = ue
    if "fig7" in only:
        summary["fig7"] = allocation.fig7(s, rngs["fig7"], trials, out, fmt, no_bars)
    if "fig8" in only:
        from irslc.experiments import tracking

        ues = max(2, round(trials * FIG8_UES_PER_100 / 100))
        res = tracking.run(s, rngs["fig8"], ues, FIG8_FRAMES, quiet=no_bars)
        summary["fig8"] = tracking.figure(res, out, fmt)
    summary["seconds"] = time.perf_counter() - t0
    write_json(out / "summary.json", summary)
    atomic_write_bytes(out / "summary.md", _markdown(summary).encode())
    return summary

"""Figures 4–7: the η sweep of Algorithm 4 for one UE, and the comparison with RACA1–3."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from irslc._core import InvalidInputError
from irslc.allocation import Allocation, Sweep, dual_bound, minimize_energy, raca
from irslc.echo import simulate_echoes
from irslc.experiments.common import chunks, ecdf, new_figure, progress, save_figure, write_csv
from irslc.localization import locate_batch
from irslc.planning import Plan, plan_allocation
from irslc.scenario import Scenario
from irslc.trial import Trial, draw_trials


def _estimates(s: Scenario, trials: Sequence[Trial], rng: np.random.Generator, quiet: bool,
               desc: str) -> np.ndarray:  # fmt: skip
    echoes = simulate_echoes(s, trials, rng)
    parts = [
        locate_batch(s, (echoes.y[r], echoes.x[r])).position
        for r in progress(chunks(len(trials), 25), desc=desc, quiet=quiet)
    ]
    return np.concatenate(parts)


def one_ue(s: Scenario, rng: np.random.Generator, quiet: bool) -> tuple[int, Plan]:
    """The first drawn UE whose plan is feasible: located by Algorithm 1, planned at the estimate."""
    for attempt in range(50):
        trial = draw_trials(s, 1, rng)[0]
        est = _estimates(s, [trial], rng, True, "")[0]
        plan = plan_allocation(s, trial, est)
        if _feasible(plan):
            return attempt, plan
    raise InvalidInputError(
        "scenario: no feasible UE in 50 draws: check its QoS targets (c_min_bits, i_min_bits)"
    )


def _feasible(plan: Plan) -> bool:
    """The plan's sweep found a feasible split (``best`` is None, or not feasible, if not)."""
    best = plan.sweep.best
    return best is not None and bool(best.feasible)


def _best(plan: Plan) -> Allocation:
    """The best allocation of a feasible plan (the figures plot only those)."""
    best = plan.sweep.best
    assert best is not None and plan.sweep.best_eta_interval is not None
    return best


def curve(s: Scenario, plan: Plan) -> Sweep:
    """The paper's Figs. 4–5 curves: Algorithm 4 on the scenario's η grid, on the planned gains
    (the plan itself, and so η*, comes from the exact sweep over every distinct split)."""
    g = plan.planned
    return minimize_energy(g.sinr_com, g.sinr_rad, etas=s.etas, c_min=s.c_min_bits,
                           i_min=s.i_min_bits, p_max=s.p_max_w)  # fmt: skip


def _eta_star(plan: Plan) -> str:
    interval = plan.sweep.best_eta_interval
    assert interval is not None  # the figures plot feasible plans only
    lo, hi = interval
    return rf"$\eta^* \in [{lo:.4g}, {hi:.4g}]$"


def fig4(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict[str, Any]:
    write_csv(out / "fig4.csv", ["eta", "n_com", "n_rad"],
              [(float(e), int(a), int(b)) for e, a, b in zip(sw.etas, sw.n_com, sw.n_rad, strict=True)])  # fmt: skip
    fig, ax = new_figure()
    a = ax[0, 0]
    a.plot(sw.etas, sw.n_com, label=r"communication subcarriers $N_\mathrm{com}$")
    a.plot(sw.etas, sw.n_rad, label=r"sensing subcarriers $N_\mathrm{rad}$")
    a.axvline(plan.sweep.best_eta, color="k", ls=":", lw=1, label=_eta_star(plan))
    a.set_xscale("log")
    a.set_xlabel(r"subcarrier allocation weight $\eta$")
    a.set_ylabel("number of subcarriers")
    a.set_title(r"Fig. 4 — subcarrier allocation vs $\eta$ (Algorithm 2)")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    save_figure(fig, out / f"fig4.{fmt}")
    b = _best(plan)
    return {"eta_star": plan.sweep.best_eta, "eta_star_interval": list(plan.sweep.best_eta_interval or ()),
            "n_com_at_eta_star": int(b.n_com), "n_rad_at_eta_star": int(b.gamma.size - b.n_com)}  # fmt: skip


def fig5(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict[str, Any]:
    com_unmet, rad_unmet = np.isnan(sw.p_com), np.isnan(sw.p_rad)
    write_csv(
        out / "fig5.csv", ["eta", "p_com_w", "p_rad_w", "total_w", "feasible", "shortfall_bits"],
        [(float(e), float(c), float(r), float(t), bool(f), float(b))
         for e, c, r, t, f, b in zip(sw.etas, sw.p_com, sw.p_rad, sw.total, sw.feasible,
                                     sw.shortfall, strict=True)],
    )  # fmt: skip
    fig, ax = new_figure(2, 1, size=(7.0, 6.4))
    a, b = ax[0, 0], ax[1, 0]
    fig.subplots_adjust(hspace=0.08)
    for x in (a, b):
        # Where each η is infeasible, and which target it misses (the power of that subset
        # is undefined there, so the curves stop).
        for mask, colour, what in ((rad_unmet, "tab:orange", "sensing"),
                                   (com_unmet, "tab:blue", "communication")):  # fmt: skip
            x.fill_between(sw.etas, 0, 1, where=mask, step="mid", color=colour, alpha=0.12,
                           lw=0, transform=x.get_xaxis_transform(),
                           label=f"infeasible η: {what} target unmet" if x is a else None)  # fmt: skip
        x.set_xscale("log")
        x.grid(alpha=0.3, which="both")
    a.plot(sw.etas, sw.p_com, label=r"communication power $P_\mathrm{com}$")
    a.plot(sw.etas, sw.p_rad, label=r"sensing power $P_\mathrm{rad}$")
    a.plot(sw.etas, sw.total, "k", lw=2, label=r"total power $P_\mathrm{com} + P_\mathrm{rad}$")
    a.plot([plan.sweep.best_eta], [_best(plan).total], "r*", ms=12,
           label=f"optimum (exact sweep) {_eta_star(plan)}")  # fmt: skip
    a.set_yscale("log")
    a.set_ylabel("power (W)")
    a.tick_params(labelbottom=False)
    n_ok = int(np.sum(sw.feasible))
    a.set_title(rf"Fig. 5 — power vs $\eta$ (Algorithms 3–4): feasible at {n_ok} of"
                f" {sw.etas.size} grid points")  # fmt: skip
    a.legend(fontsize=7.5, loc="center right")
    short = np.where(sw.feasible, np.nan, sw.shortfall)
    b.plot(sw.etas, short, color="tab:red", label="shortfall of the unmet target(s)")
    b.set_yscale("log")
    b.set_xlabel(r"subcarrier allocation weight $\eta$")
    b.set_ylabel("shortfall (bits)")
    b.legend(fontsize=7.5, loc="upper center")
    save_figure(fig, out / f"fig5.{fmt}")
    best = _best(plan)
    return {"total_w": best.total, "p_com_w": best.p_com, "p_rad_w": best.p_rad,
            "delivered_on_true_gains": plan.delivered, "delivered_rate": plan.rate,
            "delivered_mutual_information": plan.mutual_information,
            "feasible_etas": n_ok, "etas": int(sw.etas.size)}  # fmt: skip


def fig6(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict[str, Any]:
    b = _best(plan)
    idx = np.arange(1, b.gamma.size + 1)
    p_rad = np.where(~b.gamma, b.power, 0.0)
    p_com = np.where(b.gamma, b.power, 0.0)
    write_csv(out / "fig6.csv", ["subcarrier", "is_com", "p_rad_w", "p_com_w"],
              [(int(i), bool(g), float(r), float(c)) for i, g, r, c in zip(idx, b.gamma, p_rad, p_com, strict=True)])  # fmt: skip
    fig, ax = new_figure(2, 1, size=(8, 5.5))
    ax[0, 0].bar(idx, p_rad, color="tab:orange", width=0.9)
    ax[0, 0].set_ylabel("sensing power (W)")
    ax[0, 0].set_title(rf"(a) sensing power at $\eta^* = {plan.sweep.best_eta:.4g}$")
    ax[1, 0].bar(idx, p_com, color="tab:blue", width=0.9)
    ax[1, 0].set_ylabel("communication power (W)")
    ax[1, 0].set_title(rf"(b) communication power at $\eta^* = {plan.sweep.best_eta:.4g}$")
    for a in ax[:, 0]:
        a.set_xlabel("subcarrier index $n$")
        a.set_xlim(0, b.gamma.size + 1)
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 6 — joint subcarrier and power allocation")
    fig.tight_layout()
    save_figure(fig, out / f"fig6.{fmt}")
    return {"max_p_rad_w": float(p_rad.max()), "max_p_com_w": float(p_com.max())}


def fig7(
    s: Scenario, rng: np.random.Generator, n: int, out: Path, fmt: str, quiet: bool
) -> dict[str, Any]:
    """Total power of IRSLC-JSPA (Algorithm 4) vs RACA1–3 over ``n`` UEs, with the dual bound."""
    trials = draw_trials(s, n, rng)
    est = _estimates(s, trials, rng, quiet, "fig7 locate")
    kw = dict(c_min=s.c_min_bits, i_min=s.i_min_bits, p_max=s.p_max_w)
    rows = []
    for i in progress(range(n), desc="fig7 allocate", quiet=quiet):
        plan = plan_allocation(s, trials[i], est[i])
        g = plan.planned
        if not _feasible(plan):
            rows.append((i, False, *([float("nan")] * 7), False))
            continue
        seed = int(rng.integers(2**63))  # RACA2 and RACA3 on the same draws (paired)
        r = {m: raca(m, g.sinr_com, g.sinr_rad, rng=seed, draws=200, **kw)
             for m in ("RACA1", "RACA2", "RACA3")}  # fmt: skip
        bound_w = dual_bound(g.sinr_com, g.sinr_rad, **kw).lower
        rows.append((i, True, _best(plan).total, r["RACA1"].median_total,
                     r["RACA2"].median_total, r["RACA3"].median_total,
                     r["RACA2"].infeasible_share, r["RACA3"].infeasible_share, bound_w,
                     plan.delivered))  # fmt: skip
    header = ["ue", "feasible", "alg4_total_w", "raca1_total_w", "raca2_median_w",
              "raca3_median_w", "raca2_infeasible_share", "raca3_infeasible_share",
              "dual_lower_w", "delivered_on_true_gains"]  # fmt: skip
    write_csv(out / "fig7.csv", header, rows)
    tab = {h: np.array([row[j] for row in rows], dtype=float) for j, h in enumerate(header)}
    ok = tab["feasible"] > 0
    labels = {"alg4_total_w": "IRSLC-JSPA (Algorithm 4)", "raca1_total_w": "RACA1",
              "raca2_median_w": "RACA2 (median of draws)", "raca3_median_w": "RACA3 (median of draws)"}  # fmt: skip
    # Algorithm 4 and RACA1 (both exact sweeps) differ by parts per million, RACA2 and RACA3
    # likewise: distinct styles keep the curve underneath visible, and panel (c) shows the gap.
    styles = {"alg4_total_w": dict(color="tab:blue", lw=3.0, alpha=0.55),
              "raca1_total_w": dict(color="tab:orange", lw=1.3, ls="--"),
              "raca2_median_w": dict(color="tab:green", lw=3.0, alpha=0.55),
              "raca3_median_w": dict(color="tab:red", lw=1.3, ls=":")}  # fmt: skip
    fig, ax = new_figure(1, 3, size=(17.0, 4.6))
    a, b, c = ax[0, 0], ax[0, 1], ax[0, 2]
    lower = tab["dual_lower_w"][ok]
    alg4 = tab["alg4_total_w"][ok]
    floor_b, floor_c = 1e-6, 1e-9
    for key, lab in labels.items():
        v = tab[key][ok]
        fin = np.isfinite(v)
        a.step(*ecdf(v[fin]), where="post", label=lab, **styles[key])
        # The excess over the dual bound shows what the absolute CDFs hide (they overlap).
        b.step(*ecdf(np.maximum(v[fin] / lower[fin] - 1, floor_b)), where="post", label=lab,
               **styles[key])  # fmt: skip
        if key != "alg4_total_w":
            c.step(*ecdf(np.maximum(v[fin] / alg4[fin] - 1, floor_c)), where="post", label=lab,
                   **styles[key])  # fmt: skip
    a.step(*ecdf(lower), where="post", color="k", ls="--", lw=1, label="dual lower bound")
    a.set_xscale("log")
    a.set_xlabel("total transmit power (W)")
    a.set_title(f"(a) total power, {int(ok.sum())} feasible UEs of {n}")
    b.set_xscale("log")
    b.set_xlabel(rf"excess over the dual bound, $P/P_\mathrm{{bound}} - 1$ (floor {floor_b:g})")
    b.set_title("(b) distance from optimal")
    c.set_xscale("log")
    c.set_xlabel(rf"excess over Algorithm 4, $P/P_\mathrm{{Alg.\,4}} - 1$ (floor {floor_c:g})")
    c.set_title("(c) each baseline against Algorithm 4")
    for x in (a, b, c):
        x.set_ylabel("CDF over UEs")
        x.grid(alpha=0.3, which="both")
        x.legend(fontsize=8, loc="upper left")
    fig.suptitle("Fig. 7 — IRSLC-JSPA (Algorithm 4) vs RACA1–3")
    fig.tight_layout()
    save_figure(fig, out / f"fig7.{fmt}")
    gap = tab["alg4_total_w"][ok] / tab["dual_lower_w"][ok] - 1
    excess = {lab.split(" ")[0]: float(np.nanmedian(tab[k][ok] / tab["dual_lower_w"][ok] - 1))
              for k, lab in labels.items()}  # fmt: skip
    over_alg4 = {lab.split(" ")[0]: float(np.nanmedian(tab[k][ok] / alg4 - 1))
                 for k, lab in labels.items() if k != "alg4_total_w"}  # fmt: skip
    return {
        "median_excess_over_bound": excess,
        "median_excess_over_alg4": over_alg4,
        "ues": n,
        "feasible_share": float(ok.mean()),
        "median_total_w": {
            lab.split(" ")[0]: float(np.nanmedian(tab[k][ok])) for k, lab in labels.items()
        },
        "median_dual_lower_w": float(np.median(tab["dual_lower_w"][ok])),
        "alg4_gap_to_bound_median": float(np.median(gap)),
        "alg4_gap_to_bound_p90": float(np.percentile(gap, 90)),
        "delivered_share": float(np.mean(tab["delivered_on_true_gains"][ok] > 0)),
    }

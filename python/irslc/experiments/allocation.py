"""Figures 4–7: the η sweep of Algorithm 4 for one UE, and the comparison with RACA1–3."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from irslc._util import InvalidInputError
from irslc.allocation import Sweep, dual_bound, minimize_energy, raca
from irslc.echo import simulate_echoes
from irslc.experiments.common import chunks, ecdf, new_figure, progress, save_figure, write_csv
from irslc.localization import locate_batch
from irslc.planning import Plan, plan_allocation
from irslc.scenario import Scenario
from irslc.trial import draw_trials


def _estimates(s: Scenario, trials, rng, quiet: bool, desc: str) -> np.ndarray:
    echoes = simulate_echoes(s, trials, rng)
    parts = [
        locate_batch((echoes.y[r], echoes.x[r]), s).position
        for r in progress(chunks(len(trials), 25), desc=desc, quiet=quiet)
    ]
    return np.concatenate(parts)


def one_ue(s: Scenario, rng: np.random.Generator, quiet: bool) -> tuple[int, Plan]:
    """The first drawn UE whose plan is feasible: located by Algorithm 1, planned at the estimate."""
    for attempt in range(50):
        trial = draw_trials(s, 1, rng)[0]
        est = _estimates(s, [trial], rng, True, "")[0]
        plan = plan_allocation(s, trial, est)
        if plan.sweep.best.feasible:
            return attempt, plan
    raise InvalidInputError(
        "scenario: no feasible UE in 50 draws: check its QoS targets (c_min_bits, i_min_bits)"
    )


def curve(s: Scenario, plan: Plan) -> Sweep:
    """The paper's Figs. 4–5 curves: Algorithm 4 on the scenario's η grid, on the planned gains
    (the plan itself, and so η*, comes from the exact sweep over every distinct split)."""
    g = plan.planned
    return minimize_energy(g.sinr_com, g.sinr_rad, etas=s.etas, c_min=s.c_min_bits,
                           i_min=s.i_min_bits, p_max=s.p_max_w)  # fmt: skip


def _eta_star(plan: Plan) -> str:
    lo, hi = plan.sweep.best_eta_interval
    return f"η* ∈ [{lo:.4g}, {hi:.4g}]"


def fig4(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict:
    write_csv(out / "fig4.csv", ["eta", "n_com", "n_rad"],
              [(float(e), int(a), int(b)) for e, a, b in zip(sw.etas, sw.n_com, sw.n_rad, strict=True)])  # fmt: skip
    fig, ax = new_figure()
    a = ax[0, 0]
    a.plot(sw.etas, sw.n_com, label="communication subcarriers N_com")
    a.plot(sw.etas, sw.n_rad, label="sensing subcarriers N_rad")
    a.axvline(plan.sweep.best_eta, color="k", ls=":", lw=1, label=_eta_star(plan))
    a.set_xscale("log")
    a.set_xlabel("subcarrier allocation weight η")
    a.set_ylabel("number of subcarriers")
    a.set_title("Fig. 4 — subcarrier allocation vs η (Algorithm 2)")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    save_figure(fig, out / f"fig4.{fmt}")
    b = plan.sweep.best
    return {"eta_star": plan.sweep.best_eta, "eta_star_interval": list(plan.sweep.best_eta_interval),
            "n_com_at_eta_star": int(b.n_com), "n_rad_at_eta_star": int(b.gamma.size - b.n_com)}  # fmt: skip


def fig5(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict:
    write_csv(
        out / "fig5.csv", ["eta", "p_com_w", "p_rad_w", "total_w", "feasible"],
        [(float(e), float(c), float(r), float(t), bool(f))
         for e, c, r, t, f in zip(sw.etas, sw.p_com, sw.p_rad, sw.total, sw.feasible, strict=True)],
    )  # fmt: skip
    fig, ax = new_figure()
    a = ax[0, 0]
    a.plot(sw.etas, sw.p_com, label="communication power P_com")
    a.plot(sw.etas, sw.p_rad, label="sensing power P_rad")
    a.plot(sw.etas, sw.total, "k", lw=2, label="total power")
    a.plot([plan.sweep.best_eta], [plan.sweep.best.total], "r*", ms=12,
           label=f"optimum (exact sweep) {_eta_star(plan)}")  # fmt: skip
    a.set_xscale("log")
    a.set_yscale("log")
    a.set_xlabel("subcarrier allocation weight η")
    a.set_ylabel("power (W)")
    a.set_title("Fig. 5 — power vs η (Algorithms 3–4; gaps: infeasible η)")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    save_figure(fig, out / f"fig5.{fmt}")
    b = plan.sweep.best
    return {"total_w": b.total, "p_com_w": b.p_com, "p_rad_w": b.p_rad,
            "delivered_on_true_gains": plan.delivered, "delivered_rate": plan.rate,
            "delivered_mutual_information": plan.mutual_information}  # fmt: skip


def fig6(plan: Plan, sw: Sweep, out: Path, fmt: str) -> dict:
    b = plan.sweep.best
    idx = np.arange(1, b.gamma.size + 1)
    p_rad = np.where(~b.gamma, b.power, 0.0)
    p_com = np.where(b.gamma, b.power, 0.0)
    write_csv(out / "fig6.csv", ["subcarrier", "is_com", "p_rad_w", "p_com_w"],
              [(int(i), bool(g), float(r), float(c)) for i, g, r, c in zip(idx, b.gamma, p_rad, p_com, strict=True)])  # fmt: skip
    fig, ax = new_figure(2, 1, size=(8, 5.5))
    ax[0, 0].bar(idx, p_rad, color="tab:orange", width=0.9)
    ax[0, 0].set_ylabel("sensing power (W)")
    ax[0, 0].set_title(f"(a) sensing power at η* = {plan.sweep.best_eta:.3g}")
    ax[1, 0].bar(idx, p_com, color="tab:blue", width=0.9)
    ax[1, 0].set_ylabel("communication power (W)")
    ax[1, 0].set_title(f"(b) communication power at η* = {plan.sweep.best_eta:.3g}")
    for a in ax[:, 0]:
        a.set_xlabel("subcarrier index n")
        a.set_xlim(0, b.gamma.size + 1)
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 6 — joint subcarrier and power allocation")
    fig.tight_layout()
    save_figure(fig, out / f"fig6.{fmt}")
    return {"max_p_rad_w": float(p_rad.max()), "max_p_com_w": float(p_com.max())}


def fig7(s: Scenario, rng: np.random.Generator, n: int, out: Path, fmt: str, quiet: bool) -> dict:
    """Total power of IRSLC-JSPA (Algorithm 4) vs RACA1–3 over ``n`` UEs, with the dual bound."""
    trials = draw_trials(s, n, rng)
    est = _estimates(s, trials, rng, quiet, "fig7 locate")
    kw = dict(c_min=s.c_min_bits, i_min=s.i_min_bits, p_max=s.p_max_w)
    rows = []
    for i in progress(range(n), desc="fig7 allocate", quiet=quiet):
        plan = plan_allocation(s, trials[i], est[i])
        g = plan.planned
        if not plan.sweep.best.feasible:
            rows.append((i, False, *([float("nan")] * 7), False))
            continue
        seed = int(rng.integers(2**63))  # RACA2 and RACA3 on the same draws (paired)
        r = {m: raca(m, g.sinr_com, g.sinr_rad, rng=seed, draws=200, **kw)
             for m in ("RACA1", "RACA2", "RACA3")}  # fmt: skip
        lower = dual_bound(g.sinr_com, g.sinr_rad, **kw).lower
        rows.append((i, True, plan.sweep.best.total, r["RACA1"].median_total,
                     r["RACA2"].median_total, r["RACA3"].median_total,
                     r["RACA2"].infeasible_share, r["RACA3"].infeasible_share, lower,
                     plan.delivered))  # fmt: skip
    header = ["ue", "feasible", "alg4_total_w", "raca1_total_w", "raca2_median_w",
              "raca3_median_w", "raca2_infeasible_share", "raca3_infeasible_share",
              "dual_lower_w", "delivered_on_true_gains"]  # fmt: skip
    write_csv(out / "fig7.csv", header, rows)
    tab = {h: np.array([row[j] for row in rows], dtype=float) for j, h in enumerate(header)}
    ok = tab["feasible"] > 0
    labels = {"alg4_total_w": "IRSLC-JSPA (Algorithm 4)", "raca1_total_w": "RACA1",
              "raca2_median_w": "RACA2 (median of draws)", "raca3_median_w": "RACA3 (median of draws)"}  # fmt: skip
    fig, ax = new_figure(1, 2, size=(12.0, 4.4))
    a, b = ax[0, 0], ax[0, 1]
    lower = tab["dual_lower_w"][ok]
    for key, lab in labels.items():
        v = tab[key][ok]
        fin = np.isfinite(v)
        a.step(*ecdf(v[fin]), where="post", label=lab)
        # The excess over the dual bound shows what the absolute CDFs hide (they overlap).
        b.step(*ecdf(np.maximum(v[fin] / lower[fin] - 1, 1e-6)), where="post", label=lab)
    a.step(*ecdf(lower), where="post", color="k", ls="--", label="dual lower bound")
    a.set_xscale("log")
    a.set_xlabel("total transmit power (W)")
    a.set_ylabel("CDF over UEs")
    a.set_title(f"(a) total power, {int(ok.sum())} feasible UEs of {n}")
    b.set_xscale("log")
    b.set_xlabel("excess over the dual lower bound, total / bound − 1 (floored at 1e-6)")
    b.set_ylabel("CDF over UEs")
    b.set_title("(b) distance from optimal")
    for x in (a, b):
        x.grid(alpha=0.3, which="both")
        x.legend(fontsize=8)
    fig.suptitle("Fig. 7 — IRSLC-JSPA (Algorithm 4) vs RACA1–3")
    fig.tight_layout()
    save_figure(fig, out / f"fig7.{fmt}")
    gap = tab["alg4_total_w"][ok] / tab["dual_lower_w"][ok] - 1
    excess = {lab.split(" ")[0]: float(np.nanmedian(tab[k][ok] / tab["dual_lower_w"][ok] - 1))
              for k, lab in labels.items()}  # fmt: skip
    return {
        "median_excess_over_bound": excess,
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

"""Figures 2 and 3: AoA estimates at φ = 20° and the CDF of the location error."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from irslc.bound import crlb
from irslc.echo import Echo, simulate_echoes
from irslc.experiments.common import chunks, ecdf, new_figure, progress, save_figure, write_csv
from irslc.localization import locate_batch
from irslc.scenario import Scenario
from irslc.trial import draw_trials

METHOD_LABELS = {"proposed": "IRSLC (Algorithm 1)", "music": "MUSIC", "esprit": "TLS-ESPRIT"}


def _locate_all(s: Scenario, echoes: Echo, method: str, quiet: bool,
                desc: str) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """locate_batch in chunks (for the progress bar), concatenated."""
    parts = [
        locate_batch(s, (echoes.y[r], echoes.x[r]), method=method)
        for r in progress(chunks(len(echoes), 25), desc=desc, quiet=quiet)
    ]
    return (np.concatenate([p.position for p in parts]), np.concatenate([p.aoa for p in parts]))


def fig2(
    s: Scenario, rng: np.random.Generator, n: int, out: Path, fmt: str, quiet: bool
) -> dict[str, Any]:
    """AoA estimates of Algorithm 1 over ``n`` Monte Carlo frames with φ = 20° (paper Fig. 2)."""
    trials = draw_trials(s, n, rng, angle=np.radians(20.0))
    echoes = simulate_echoes(s, trials, rng)
    pos, aoa = _locate_all(s, echoes, "proposed", quiet, "fig2 locate")
    true_deg = np.array([np.degrees(t.ue_angle) for t in trials])
    est_deg = np.degrees(aoa)
    err = np.linalg.norm(pos - np.array([t.ue_position for t in trials]), axis=1)
    write_csv(
        out / "fig2.csv",
        ["frame", "aoa_true_deg", "aoa_est_deg", "position_error_m"],
        [(i, true_deg[i], est_deg[i], err[i]) for i in range(n)],
    )
    fig, ax = new_figure(1, 2, size=(10, 3.8))
    frames = np.arange(1, n + 1)
    for a, title in zip(ax[0], ("(a) all frames", "(b) zoomed"), strict=True):
        a.plot(frames, est_deg, "o", ms=3.5, label=r"estimated AoA $\hat\theta_0$ (eq. 37)")
        a.axhline(20.0, color="k", lw=1, ls="--", label="true AoA 20°")
        a.set_xlabel("Monte Carlo frame")
        a.set_ylabel("AoA (deg)")
        a.set_title(title)
        a.grid(alpha=0.3)
    dev = np.abs(est_deg - 20.0)
    half = max(3 * float(np.median(dev)) * 1.4826, 0.05)
    ax[0, 0].set_ylim(0, 40)
    ax[0, 1].set_ylim(20 - half, 20 + half)
    ax[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Fig. 2 — AoA estimation, $N_T = {s.n_tx}$, $N_R = {s.n_rx}$, {n} frames")
    fig.tight_layout()  # room for the suptitle above the panel titles
    save_figure(fig, out / f"fig2.{fmt}")
    return {
        "frames": n,
        "aoa_error_deg_median": float(np.median(dev)),
        "aoa_error_deg_p90": float(np.percentile(dev, 90)),
        "aoa_rmse_deg": float(np.sqrt(np.mean(dev**2))),
    }


def fig3(
    s: Scenario, rng: np.random.Generator, n: int, out: Path, fmt: str, quiet: bool
) -> dict[str, Any]:
    """CDF of the location error: Algorithm 1 vs MUSIC vs TLS-ESPRIT, N_T + N_R = 8 and 16,
    with the CDF of the PEB (paper Fig. 3)."""
    rows = []
    summary: dict[str, Any] = {}
    fig, ax = new_figure(1, 2, size=(10, 4))
    for col, n_ant in enumerate((4, 8)):
        sa = s.replace(n_tx=n_ant, n_rx=n_ant)
        trials = draw_trials(sa, n, rng)
        echoes = simulate_echoes(sa, trials, rng)
        truth = np.array([t.ue_position for t in trials])
        key = f"{2 * n_ant}_antennas"
        summary[key] = {}
        curves = {}
        for method in ("proposed", "music", "esprit"):
            pos, _ = _locate_all(sa, echoes, method, quiet, f"fig3 {n_ant}+{n_ant} {method}")
            err = np.linalg.norm(pos - truth, axis=1)
            curves[method] = err
            summary[key][method] = {
                "median_error_m": float(np.median(err)),
                "p90_error_m": float(np.percentile(err, 90)),
            }
        peb = np.array([crlb(sa, t, echoes[i]).peb for i, t in enumerate(trials)])
        summary[key]["median_peb_m"] = float(np.median(peb))
        for method, err in curves.items():
            rows += [(n_ant, n_ant, method, i, float(e)) for i, e in enumerate(err)]
        rows += [(n_ant, n_ant, "peb", i, float(p)) for i, p in enumerate(peb)]
        a = ax[0, col]
        for method, err in curves.items():
            a.step(*ecdf(err), where="post", label=METHOD_LABELS[method])
        a.step(*ecdf(peb), where="post", color="k", ls="--", label="PEB (CRLB)")
        a.set_xscale("log")
        a.set_xlabel("location error (m)")
        a.set_ylabel("CDF")
        a.set_title(f"$N_T + N_R = {2 * n_ant}$")
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Fig. 3 — CDF of location error, {n} trials per antenna count")
    fig.tight_layout()
    save_figure(fig, out / f"fig3.{fmt}")
    write_csv(out / "fig3.csv", ["n_tx", "n_rx", "method", "trial", "error_m"], rows)
    return summary

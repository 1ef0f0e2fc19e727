"""Command line: ``irslc reproduce`` (Figures 2–7) and ``irslc simulate`` (one trial)."""

from __future__ import annotations

import argparse
import sys

import numpy as np


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and a one-line message (no traceback)."""

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main()
        self.exit(2, f"irslc: error: {message}\n")


def _scenario(path: str | None):
    from irslc.scenario import Scenario

    return Scenario.paper() if path is None else Scenario.from_toml(path)


def cmd_simulate(args: argparse.Namespace) -> int:
    from irslc._util import as_rng
    from irslc.echo import simulate_echo
    from irslc.gains import link_gains
    from irslc.trial import draw_trial

    s = _scenario(args.config)
    rng = as_rng(args.seed, "--seed")
    t = draw_trial(s, rng)
    e = simulate_echo(s, t, rng)
    g = link_gains(s, t)
    clean = simulate_echo(s, t, np.random.default_rng(args.seed), noise=False)
    snr = np.mean(np.abs(clean.y) ** 2) / e.noise_variance
    out = [
        f"irslc simulate  (seed {args.seed}, {s.n_tx} + {s.n_rx} antennas, K = {s.n_scatterers},"
        f" beam '{e.beam}' at {np.degrees(e.prior_direction):.1f}°)",
        f"UE      position ({t.ue_position[0]:.2f}, {t.ue_position[1]:.2f}) m, range"
        f" {t.ue_distance:.2f} m, angle {np.degrees(t.ue_angle):.2f}°, speed {t.ue_speed:.2f} m/s"
        f" (Doppler {t.doppler(s) / 1e3:.2f} kHz)",
        "paths   k   length c·τ (m)   delay (ns)   AoA (deg)   |α| (dB)",
    ]
    for k in range(t.n_scatterers + 1):
        kind = "DR " if k == 0 else "IDR"
        out.append(
            f"        {k} {kind} {t.path_lengths[k]:10.2f}   {t.delays[k] * 1e9:10.2f}"
            f"   {np.degrees(t.aoas[k]):9.2f}   {20 * np.log10(abs(t.alphas[k])):8.2f}"
        )
    out += [
        f"echo    y {e.y.shape}, per-antenna SNR {10 * np.log10(snr):.1f} dB, noise variance"
        f" {e.noise_variance:.3e} W",
        f"SINR    sensing  {g.sinr_rad.min():.3g} .. {g.sinr_rad.max():.3g} per W over"
        f" {s.n_carriers} subcarriers",
        f"        comm.    {g.sinr_com.min():.3g} .. {g.sinr_com.max():.3g} per W"
        f" (β = {10 * np.log10(g.beta):.1f} dB)",
    ]
    print("\n".join(out))
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from irslc.experiments import FIGURES, reproduce

    only = tuple(f.strip() for f in args.only.split(",") if f.strip()) if args.only else FIGURES
    s = _scenario(args.config)
    summary = reproduce(args.out, trials=args.trials, seed=args.seed, scenario=s, only=only,
                        fmt=args.format, quiet=args.quiet)  # fmt: skip
    if not args.quiet:
        print(f"irslc reproduce: {', '.join(summary['figures'])} written to {args.out}/"
              f" in {summary['seconds']:.1f} s (summary.md, summary.json)")  # fmt: skip
    return 0


def build_parser() -> argparse.ArgumentParser:
    from irslc import __version__

    p = _Parser(prog="irslc", description="Integrated radar sensing, location and communication.")
    p.add_argument("--version", action="version", version=f"irslc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sim = sub.add_parser("simulate", help="draw one trial, simulate its echo, print a summary")
    sim.add_argument("--config", help="scenario TOML file (default: the paper preset)")
    sim.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sim.set_defaults(func=cmd_simulate)
    rep = sub.add_parser("reproduce", help="regenerate the paper's Figures 2-7 with their data")
    rep.add_argument(
        "--out", default="irslc-figures", help="output directory (default irslc-figures)"
    )
    rep.add_argument(
        "--trials", type=int, default=100, help="Monte Carlo trials per figure (default 100)"
    )
    rep.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    rep.add_argument("--config", help="scenario TOML file (default: the paper preset)")
    rep.add_argument("--only", help="comma-separated subset, e.g. fig2,fig3")
    rep.add_argument("--format", default="png", choices=["png", "pdf", "svg"], help="image format")
    rep.add_argument("--quiet", action="store_true", help="no progress bars or messages")
    rep.set_defaults(func=cmd_reproduce)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as e:
        print(f"irslc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Command line: ``irslc reproduce`` (Figures 2–8), ``irslc simulate`` (one trial),
``irslc track`` (moving UEs) and ``irslc study`` (a Monte Carlo study over a parameter grid).

Every command prints an error as one line naming the flag or the file and exits 2; Ctrl-C
prints ``irslc: interrupted`` and exits 130. Files are written atomically with mode 0644;
``--clean`` deletes the command's own files of an earlier run in ``--out`` (without it, a
warning lists them); tqdm bars only when stderr is a terminal, unless ``--progress``.
``irslc --help`` and ``irslc COMMAND --help`` list the options.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import os
import signal
import sys
import textwrap
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, TypeVar

import numpy as np

if TYPE_CHECKING:
    from irslc.scenario import Scenario

#: The files of ``irslc track`` (what ``--clean`` may delete; name "track").
TRACK_OUTPUTS = ("track.png", "track.pdf", "track.svg", "track.csv", "track_summary.json",
                 "track_summary.md")  # fmt: skip
#: The files of ``irslc study`` (``--clean`` starts the study over).
STUDY_OUTPUTS = ("results.parquet", "parts/*.parquet", "manifest.json", "summary.json",
                 "summary.md", "study.png")  # fmt: skip


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and a one-line message (no traceback)."""

    def error(self, message: str) -> NoReturn:  # pragma: no cover - exercised through main()
        self.exit(2, f"irslc: error: {message}\n")


_Command = TypeVar("_Command", bound=Callable[[argparse.Namespace], int])

_COMMAND_SECTIONS = """

Parameters
----------
args : argparse.Namespace
{parsed}

Returns
-------
int
{returns}

Raises
------
{error}
{when}"""


def _command(
    parsed: str, error: str, when: str, returns: str = "The exit code, 0."
) -> Callable[[_Command], _Command]:
    """Completes a ``cmd_*`` docstring with the sections every command shares.

    ``args`` holds the ``parsed`` flags, the handler returns the exit code (``returns``) and
    raises ``error`` ``when`` a flag or file is bad (:func:`main` prints the message).
    """

    def fill(text: str) -> str:
        return textwrap.fill(text, 95, initial_indent="    ", subsequent_indent="    ")

    def document(f: _Command) -> _Command:
        sections = _COMMAND_SECTIONS.format(
            parsed=fill(f"The parsed {parsed}."),
            returns=fill(returns),
            error=error,
            when=fill(f"{when} (:func:`main` prints it)."),
        )
        f.__doc__ = inspect.cleandoc(f.__doc__ or "") + sections
        return f

    return document


@contextlib.contextmanager
def _flags(**flags: str) -> Iterator[None]:
    """Re-word an error about a keyword argument (``seed: ...``) as one about the command-line
    flag it came from (``--seed: ...``)."""
    from irslc import InvalidInputError

    try:
        yield
    except InvalidInputError as e:
        msg = str(e)
        for arg, flag in flags.items():
            if msg.startswith(f"{arg}:"):
                raise InvalidInputError(flag + msg[len(arg) :]) from None
        raise


@contextlib.contextmanager
def _stale_warning(command: str, out: Path, patterns: Sequence[str]) -> Iterator[None]:
    """Warn (on stderr) about files of an earlier run in ``out`` that this run did not rewrite."""
    from irslc.experiments.common import own_outputs, recording_writes

    with recording_writes() as written:
        yield
    stale = [p for p in own_outputs(out, patterns) if p not in written]
    if stale:
        names = ", ".join(p.name for p in stale[:5]) + (", ..." if len(stale) > 5 else "")
        print(f"irslc {command}: warning: {len(stale)} file(s) in {out}/ are from an earlier"
              f" run, not this one ({names}); --clean removes them first", file=sys.stderr)  # fmt: skip


def _bars(args: argparse.Namespace) -> bool:
    """tqdm bars: with ``--progress``, else when not ``--quiet`` and stderr is a terminal."""
    from irslc.experiments.common import show_progress

    return show_progress(args.quiet, True if args.progress else None)


def _scenario(path: str | None) -> Scenario:
    from irslc.scenario import Scenario

    return Scenario.paper() if path is None else Scenario.from_toml(path)


@_command(
    "``--config`` (a scenario TOML file, None for the paper preset) and ``--seed`` (≥ 0)",
    "irslc.InvalidInputError",
    "When ``--seed`` is negative or the scenario file is invalid",
)
def cmd_simulate(args: argparse.Namespace) -> int:
    """``irslc simulate``: draw one trial, simulate its echo and print a summary."""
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


@_command(
    "``--out``, ``--trials``, ``--seed``, ``--config``, ``--only``, ``--format``, ``--quiet``,"
    " ``--progress`` and ``--clean``",
    "ValueError",
    "When a flag's value is invalid; the message names the flag",
)
def cmd_reproduce(args: argparse.Namespace) -> int:
    """``irslc reproduce``: regenerate the paper's Figures 2–7 with their data and a summary."""
    from irslc.experiments import FIGURES, reproduce
    from irslc.experiments.reproduce import OUTPUTS

    only = tuple(f.strip() for f in args.only.split(",") if f.strip()) if args.only else FIGURES
    s = _scenario(args.config)
    with (
        _flags(trials="--trials", seed="--seed", only="--only", out="--out", fmt="--format"),
        _stale_warning("reproduce", Path(args.out), () if args.clean else OUTPUTS),
    ):
        summary = reproduce(args.out, trials=args.trials, seed=args.seed, scenario=s, only=only,
                            fmt=args.format, quiet=args.quiet, progress=_bars(args),
                            clean=args.clean)  # fmt: skip
    if not args.quiet:
        print(f"irslc reproduce: {', '.join(summary['figures'])} written to {args.out}/"
              f" in {summary['seconds']:.1f} s (summary.md, summary.json)")  # fmt: skip
    return 0


@_command(
    "``--ues``, ``--frames``, ``--seed``, ``--workers``, ``--config``, ``--out``, ``--format``,"
    " ``--quiet``, ``--progress`` and ``--clean``",
    "ValueError",
    "When a flag's value is invalid or ``--out`` cannot be created; the message names the flag",
)
def cmd_track(args: argparse.Namespace) -> int:
    """``irslc track``: track moving UEs frame after frame and serve them (Fig. 8)."""
    from irslc._util import check_int
    from irslc.experiments import tracking
    from irslc.experiments.common import remove_outputs

    ues = check_int("--ues", args.ues, low=1, high=100000)
    frames = check_int("--frames", args.frames, low=1, high=1000000)
    seed = check_int("--seed", args.seed, low=0)
    workers = check_int("--workers", args.workers, low=1, high=1024)
    s = _scenario(args.config)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--out: cannot create {str(out)!r}: {e.strerror}") from None
    if args.clean:
        remove_outputs(out, TRACK_OUTPUTS)
    with _stale_warning("track", out, TRACK_OUTPUTS):
        res = tracking.run(s, np.random.default_rng(seed), ues, frames, quiet=not _bars(args),
                           workers=workers)  # fmt: skip
        summary = tracking.figure(res, out, args.format, name="track")
        summary["seed"] = seed
        tracking.write_summary(summary, out)
    if not args.quiet:
        p = summary["posterior"]
        print(f"irslc track: {ues} UEs × {frames} frames; delivered"
              f" {100 * p['0.95']['delivered']:.1f} % at confidence 0.95 (median energy"
              f" {100 * p['0.95']['median_overhead']:.2f} % over the oracle); written to {out}/")  # fmt: skip
    return 0


@_command(
    "``file`` (the study TOML), ``--out``, ``--workers``, ``--scheduler``, ``--quiet``,"
    " ``--progress`` and ``--clean``",
    "irslc.study.StudyError",
    "When both ``--workers`` and ``--scheduler`` are given, or the study file or a flag is invalid",
    returns="The exit code: 0, or 130 after Ctrl-C (the finished chunks are kept; the same"
    " command resumes).",
)
def cmd_study(args: argparse.Namespace) -> int:
    """``irslc study``: run, or resume, a Monte Carlo study over a parameter grid."""
    from irslc.study import Study, StudyError, StudyInterrupted, connect

    if args.workers is not None and args.scheduler is not None:
        raise StudyError("--workers and --scheduler: give one of them, not both")
    study = Study.from_toml(args.file)
    if args.clean and Path(args.out).is_dir():
        from irslc.experiments.common import remove_outputs

        remove_outputs(Path(args.out), STUDY_OUTPUTS)
    client = cluster = None
    if args.workers is not None or args.scheduler is not None:
        client, cluster = connect(args.scheduler, args.workers)
    try:
        study.run(args.out, client, quiet=args.quiet, progress=True if args.progress else None,
                  return_frame=False)  # fmt: skip
    except StudyInterrupted as e:
        print(f"irslc study: {e}; run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return 0


def _output_flags(p: argparse.ArgumentParser, clean: str | None = None) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bars or messages")
    p.add_argument("--progress", action="store_true",
                   help="progress bars even when stderr is not a terminal")  # fmt: skip
    p.add_argument("--clean", action="store_true",
                   help=clean or "delete this command's files from an earlier run in --out first"
                   " (without it, a warning lists them)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The ``irslc`` argument parser, with its subcommands simulate, reproduce, track and study.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each subcommand sets ``func`` to its ``cmd_*`` entry point.
    """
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
    _output_flags(rep)
    rep.set_defaults(func=cmd_reproduce)
    trk = sub.add_parser("track", help="track moving UEs frame after frame and serve them (Fig. 8)")
    trk.add_argument("--ues", type=int, default=8, help="moving UEs (default 8)")
    trk.add_argument("--frames", type=int, default=50, help="frames per UE (default 50)")
    trk.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    trk.add_argument("--workers", type=int, default=1,
                     help="processes to run the UEs on (default 1; the result is the same)")  # fmt: skip
    trk.add_argument("--config", help="scenario TOML file (default: the paper preset)")
    trk.add_argument("--out", default="irslc-track", help="output directory (default irslc-track)")
    trk.add_argument("--format", default="png", choices=["png", "pdf", "svg"], help="image format")
    _output_flags(trk)
    trk.set_defaults(func=cmd_track)
    stu = sub.add_parser("study", help="run a Monte Carlo study over a parameter grid (resumable)")
    stu.add_argument("file", help="study TOML file ([study], [scenario], [grid]; see the README)")
    stu.add_argument("--out", default="irslc-study", help="study folder (default irslc-study)")
    stu.add_argument("--workers", type=int, help="run on a local Dask cluster of N processes")
    stu.add_argument("--scheduler", help="run on an existing Dask cluster, e.g. tcp://host:8786")
    _output_flags(stu, clean="delete the study's files in --out first and start over")
    stu.set_defaults(func=cmd_study)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``) and return the exit code.

    Parameters
    ----------
    argv : list of str or None
        The arguments after ``irslc``.

    Returns
    -------
    int
        0 on success, 2 for a bad argument or file (the one-line message is on stderr), 130
        after Ctrl-C.

    Examples
    --------
    >>> main(["simulate", "--seed", "3"])  # doctest: +ELLIPSIS
    irslc simulate  (seed 3, 8 + 8 antennas, K = 2, beam 'steered' at ...°)
    UE      position (...
    ...
    0
    >>> main(["simulate", "--seed", "-1"])  # the message went to stderr
    2
    """
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
        sys.stdout.flush()  # a reader that left (``irslc simulate | head``) shows up here
        return code
    except BrokenPipeError:
        # The reader of stdout left: stop quietly, as a Unix filter killed by SIGPIPE does
        # (exit 141 = 128 + SIGPIPE), and point stdout at /dev/null so that the interpreter's
        # final flush does not print a second error.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except (ValueError, OSError) as e:
        print(f"irslc: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("irslc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

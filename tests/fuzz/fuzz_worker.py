"""The fuzz worker: a long-lived process that executes calls and reports each outcome.

Protocol (binary, on the worker's inherited stdin/stdout pipes, which it moves off fds 0/1 so
that nothing the package prints can corrupt them): the parent sends a 4-byte big-endian length
and a pickled :class:`fuzz_recipes.Call`; the worker answers with a length and a pickled dict
``{"cls": outcome class, "detail": str}``. A crash or a hang is seen by the parent (EOF or its
watchdog), which records it and starts a new worker.

Outcome classes: ok, named_error, unnamed_error, panic, setup_error (the arguments could not be
built: not a finding about the called function) and the property failures feasible_but_short,
power_out_of_range, bound_inverted, converged_non_finite, converged_off_scene,
non_finite_output, and check_error (a bug of this suite's checker). The parent adds abort and
hang.
"""

from __future__ import annotations

import inspect
import math
import os
import pickle
import re
import struct
import sys
import traceback
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from fuzz_recipes import Call, build  # noqa: E402

LN2 = math.log(2.0)


class Finding(Exception):
    """A property failure: ``cls`` is the outcome class."""

    def __init__(self, cls: str, detail: str):
        super().__init__(detail)
        self.cls = cls


# ---------------------------------------------------------------------------------------------
# Resolving the called function and naming its arguments


def resolve(fn: str):
    if fn.startswith("check."):
        return globals()["composite_" + fn.removeprefix("check.")]
    import irslc
    import irslc.planning  # noqa: F401
    from irslc import _core

    if fn.startswith("irslc._core.Problem."):
        return _problem_method(getattr(_core.Problem, fn.removeprefix("irslc._core.Problem.")))
    if fn.startswith("irslc._core."):
        return getattr(_core, fn.removeprefix("irslc._core."))
    if fn == "irslc.Scenario":
        return irslc.Scenario
    if fn.startswith("irslc.Scenario."):
        return getattr(irslc.Scenario, fn.removeprefix("irslc.Scenario."))
    if fn.startswith("irslc.planning."):
        return getattr(irslc.planning, fn.removeprefix("irslc.planning."))
    return getattr(irslc, fn.removeprefix("irslc."))


#: The arguments of ``_core.Problem``, which a call of one of its methods gives first.
PROBLEM = ("sinr_com", "sinr_rad", "c_min", "i_min", "p_max")


def _problem_method(method):
    """``_core.Problem(*PROBLEM).method(*rest)`` as one function of the problem's arguments
    and the method's (its signature names both, for ``argument_names``)."""
    from irslc import _core

    def call(sinr_com, sinr_rad, c_min, i_min, p_max, *args, **kwargs):
        return method(_core.Problem(sinr_com, sinr_rad, c_min, i_min, p_max), *args, **kwargs)

    own = [p for p in inspect.signature(method).parameters.values() if p.name != "self"]
    first = [inspect.Parameter(n, inspect.Parameter.POSITIONAL_OR_KEYWORD) for n in PROBLEM]
    call.__signature__ = inspect.Signature(first + own)  # type: ignore[attr-defined]
    return call


#: Documented names of the parts of an argument (``locate``'s ``echo`` is "the received y").
ALIASES = {
    "irslc.locate": {"y", "x"},
    "irslc.locate_batch": {"y", "x"},
    # "prior: ..." for a row of priors; the baselines name the `frame` field they lack
    "irslc._core.locate_batch": {"prior", "n_sub", "n_rx"},
}


def argument_names(call: Call, f) -> set[str]:
    names = set(call.kwargs)
    try:
        names |= set(inspect.signature(f).parameters)
    except (TypeError, ValueError):
        pass
    if call.fn.startswith("irslc.Scenario") or "scenario" in names:
        import irslc  # a scenario's field ("n_rx: ...") names the part of it at fault

        names |= {f"Scenario.{x.name}" for x in fields(irslc.Scenario)}
        names |= {x.name for x in fields(irslc.Scenario)}
        names.add("Scenario field")
        names.add("changes")
    names |= ALIASES.get(call.fn, set())
    names.discard("self")
    names.discard("cls")
    return names


def names_argument(msg: str, names: set[str], paths: list[str]) -> bool:
    if any(p and p in msg for p in paths):
        return True
    for n in names:
        if re.search(rf"(?<![\w.]){re.escape(n)}(?![\w])", msg):
            return True
    return False


# ---------------------------------------------------------------------------------------------
# Properties of results


def _finite(a) -> bool:
    a = np.asarray(a)
    if a.dtype == object or a.dtype.kind not in "fciub":
        return True
    return bool(np.all(np.isfinite(a)))


def log2_1p(x: np.ndarray) -> np.ndarray:
    """log2(1 + x) without overflow for huge x (x·g may overflow where log2 does not)."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(all="ignore"):
        return np.log1p(x) / LN2


def rates(power, g) -> float:
    """Σ log2(1 + P g), computed as log2 P + log2 g when the product overflows."""
    p = np.asarray(power, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    with np.errstate(all="ignore"):
        prod = p * g
        big = ~np.isfinite(prod) | (prod > 1e300)
        safe = np.where(big, 0.0, prod)
        r = np.where(big, np.log2(np.where(p > 0, p, 1.0)) + np.log2(np.where(g > 0, g, 1.0)), 0.0)
        r = r + np.where(big, 0.0, np.log1p(safe) / LN2)
    return float(np.sum(r))


def check_joint(
    name: str,
    gamma,
    power,
    feasible: bool,
    sc,
    sr,
    c_min,
    i_min,
    p_max,
    rate=None,
    mi=None,
    com_ok=None,
    rad_ok=None,
) -> None:
    """The honesty of one joint allocation against the inputs it was computed from."""
    power = np.asarray(power, dtype=np.float64)
    gamma = np.asarray(gamma, dtype=bool)
    if not _finite(power):
        raise Finding(
            "non_finite_output", f"{name}.power has NaN/inf: {power[~np.isfinite(power)][:4]}"
        )
    if power.size and (power.min() < 0 or power.max() > p_max * (1 + 1e-12)):
        raise Finding(
            "power_out_of_range",
            f"{name}.power outside [0, p_max={p_max!r}]: min {power.min()!r} max {power.max()!r}",
        )
    for label, v in (("rate", rate), ("mutual_information", mi)):
        if v is not None and not math.isfinite(v):
            raise Finding("non_finite_output", f"{name}.{label} = {v!r}")
    sc = np.asarray(sc, dtype=np.float64)
    sr = np.asarray(sr, dtype=np.float64)
    c = rates(power[gamma], sc[gamma])
    i = rates(power[~gamma], sr[~gamma])
    checks = []
    if feasible or com_ok:
        checks.append(("communication", c, c_min))
    if feasible or rad_ok:
        checks.append(("sensing", i, i_min))
    for label, got, want in checks:
        if not got >= want * (1 - 1e-12):
            raise Finding(
                "feasible_but_short",
                f"{name}: says {label} met but the powers give {got!r} < target {want!r}"
                f" (reported rate {rate!r}, MI {mi!r})",
            )


def check_allocation(name, a, sc, sr, c_min, i_min, p_max) -> None:
    check_joint(
        name, a.gamma, a.power, a.feasible, sc, sr, c_min, i_min, p_max, a.rate,
        a.mutual_information, a.failed not in ("communication", "both"),
        a.failed not in ("sensing", "both"),
    )  # fmt: skip
    for label in ("p_com", "p_rad", "total", "shortfall_com", "shortfall_rad"):
        v = getattr(a, label)
        if not math.isfinite(v):
            raise Finding("non_finite_output", f"{name}.{label} = {v!r}")


def check_sweep(name, sw, sc, sr, c_min, i_min, p_max) -> None:
    if sw.best.feasible:
        check_allocation(f"{name}.best", sw.best, sc, sr, c_min, i_min, p_max)
    feas = np.asarray(sw.feasible)
    for label in ("p_com", "p_rad", "total"):
        v = np.asarray(getattr(sw, label))
        if not _finite(v[feas]):
            raise Finding("non_finite_output", f"{name}.{label} NaN/inf at a feasible η")
    if not _finite(sw.shortfall):
        raise Finding("non_finite_output", f"{name}.shortfall has NaN/inf")
    if sw.best_index is not None and not feas[sw.best_index]:
        raise Finding("feasible_but_short", f"{name}: best_index {sw.best_index} is infeasible")


def check_dual(name, lower, upper, status, alloc_check) -> None:
    if math.isnan(lower) or math.isnan(upper):
        raise Finding("non_finite_output", f"{name}: lower {lower!r} upper {upper!r}")
    if not lower <= upper:
        raise Finding("bound_inverted", f"{name}: lower {lower!r} > upper {upper!r} ({status})")
    alloc_check()


def check_fits(name, position, cost, converged, proposed: bool, depth=None) -> None:
    position = np.asarray(position, dtype=np.float64).reshape(-1, 2)
    cost = np.asarray(cost, dtype=np.float64).reshape(-1)
    conv = np.asarray(converged, dtype=bool).reshape(-1)
    for t in range(position.shape[0]):
        fin = bool(np.all(np.isfinite(position[t])))
        if conv[t] and (not fin or (proposed and not math.isfinite(cost[t]))):
            raise Finding(
                "converged_non_finite",
                f"{name}[{t}]: converged with position {position[t]!r} cost {cost[t]!r}",
            )
        if conv[t] and depth is not None and not depth[t] > 0:
            raise Finding(
                "converged_off_scene",
                f"{name}[{t}]: converged at {position[t]!r}, not in front of the array"
                f" (depth {depth[t]!r})",
            )
        if not fin:
            raise Finding("non_finite_output", f"{name}[{t}]: position {position[t]!r}")


def check_location(name, loc, scenario) -> None:
    pos = np.asarray(loc.position, dtype=np.float64).reshape(-1, 2)
    depth = (pos - np.array(scenario.bs_position_m)) @ np.array(scenario.normal)
    check_fits(name, pos, loc.cost, loc.converged, loc.method == "proposed", depth)
    for label in ("speed", "aoa", "gains"):
        if not _finite(getattr(loc, label)):
            raise Finding("non_finite_output", f"{name}.{label} has NaN/inf")


def generic_finite(name: str, r: Any, allow_inf: bool = False, depth: int = 0) -> None:
    """No NaN anywhere in a returned structure (inf allowed with ``allow_inf``)."""
    if depth > 4:
        return
    if isinstance(r, np.ndarray) or isinstance(r, (float, np.floating, complex)):
        a = np.asarray(r)
        if a.dtype.kind in "fc":
            bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
            if np.any(bad):
                raise Finding("non_finite_output", f"{name} has NaN{'' if allow_inf else '/inf'}")
        return
    if isinstance(r, dict):
        for k, v in r.items():
            generic_finite(f"{name}[{k!r}]", v, allow_inf, depth + 1)
    elif isinstance(r, (tuple, list)):
        for k, v in enumerate(r[:64]):
            generic_finite(f"{name}[{k}]", v, allow_inf, depth + 1)
    elif is_dataclass(r):
        for f in fields(r):
            generic_finite(f"{name}.{f.name}", getattr(r, f.name), allow_inf, depth + 1)
    elif type(r).__module__ == "irslc._core":  # a result object: its public attributes
        for k in (k for k in dir(r) if not k.startswith("_")):
            generic_finite(f"{name}.{k}", getattr(r, k), allow_inf, depth + 1)


def _alloc_inputs(call: Call, args: tuple, kwargs: dict, offset: int = 0):
    """(sinr_com, sinr_rad, c_min, i_min, p_max) as the allocation functions got them: the
    public ones with keyword targets, ``_core.Problem``'s methods all five first."""
    core = call.fn.startswith("irslc._core.")
    sc, sr = (args[0], args[1]) if core else (args[offset], args[offset + 1])
    c, i, p = args[2:5] if core else (kwargs["c_min"], kwargs["i_min"], kwargs["p_max"])
    return np.asarray(sc, np.float64), np.asarray(sr, np.float64), float(c), float(i), float(p)


def check_result(call: Call, args: tuple, kwargs: dict, r: Any) -> None:
    fn = call.fn.rsplit(".", 1)[-1]
    core = call.fn.startswith("irslc._core.")
    # the core's allocation results carry the dataclasses' field names: one check for both
    if fn == "allocate":
        check_allocation("allocate", r, *_alloc_inputs(call, args, kwargs))
    elif fn in ("minimize_energy", "sweep"):
        check_sweep("sweep", r, *_alloc_inputs(call, args, kwargs))
    elif fn == "raca":
        inp = _alloc_inputs(call, args, kwargs, 1)
        check_sweep("raca.sweep", r.sweep, *inp)
        if r.allocation is not None:
            check_allocation("raca.allocation", r.allocation, *inp)
        if math.isnan(r.infeasible_share):
            raise Finding("non_finite_output", "raca.infeasible_share is NaN")
        if r.name != "RACA1" and math.isnan(r.median_total):
            raise Finding("non_finite_output", "raca.median_total is NaN")
    elif fn == "dual_bound":
        inp = _alloc_inputs(call, args, kwargs)
        check_dual(
            "dual_bound", r.lower, r.upper, r.status,
            lambda: check_allocation("dual_bound.allocation", r.allocation, *inp),
        )  # fmt: skip
        if r.allocation.feasible and r.upper != r.allocation.total:
            raise Finding(
                "bound_inverted", f"upper {r.upper!r} != feasible total {r.allocation.total!r}"
            )
        if r.status not in ("optimal", "infeasible", "ceiling", "iteration_limit"):
            raise Finding("unnamed_error", f"dual_bound.status = {r.status!r}")
    elif not core and fn == "plan_allocation":
        s = args[0]
        check_sweep("plan.sweep", r.sweep, r.planned.sinr_com, r.planned.sinr_rad,
                    s.c_min_bits, s.i_min_bits, s.p_max_w)  # fmt: skip
        generic_finite("plan.planned", r.planned)
        generic_finite("plan.actual", r.actual)
        if not (math.isfinite(r.rate) and math.isfinite(r.mutual_information)):
            raise Finding("non_finite_output", f"plan rate {r.rate!r} MI {r.mutual_information!r}")
    elif not core and fn == "locate":
        check_location("locate", r, args[0])
    elif not core and fn == "locate_batch":
        check_location("locate_batch", r, args[0])
    elif not core and fn == "crlb":
        generic_finite("crlb", r, allow_inf=True)
    elif not core:
        generic_finite(fn, r)
    elif fn == "alloc_subset":
        g, target, p_max = np.asarray(args[0]), float(args[1]), float(args[2])
        p = np.asarray(r.power)
        if not _finite(p):
            raise Finding("non_finite_output", f"alloc_subset.power has NaN/inf: {p[:4]!r}")
        if p.size and (p.min() < 0 or p.max() > p_max * (1 + 1e-12)):
            raise Finding("power_out_of_range", f"alloc_subset.power in [{p.min()!r}, {p.max()!r}]")
        if r.feasible and not rates(p, g) >= target * (1 - 1e-12):
            raise Finding("feasible_but_short", f"alloc_subset: {rates(p, g)!r} < {target!r}")
    elif fn == "fit_state":
        check_fits(fn, r.position, r.cost, r.converged, True)
        if r.converged:
            generic_finite(fn, [r.position, r.speed, r.idr_angles, r.idr_lengths])
    elif fn == "locate_batch":
        proposed = (args[3] if len(args) > 3 else kwargs.get("method")) == "proposed"
        conv = np.asarray(r.converged, bool)
        check_fits(fn, r.position, r.cost if proposed else np.zeros(conv.size), conv,
                   proposed)  # fmt: skip
        if proposed:
            parts = ("position", "speed", "idr_angles", "idr_lengths")
            generic_finite(fn, [np.asarray(getattr(r, f))[conv] for f in parts])
        else:
            generic_finite(fn, [getattr(r, f) for f in ("position", "speed", "aoa", "gains")])
    elif fn == "crlb":
        generic_finite(fn, r, allow_inf=True)
    else:
        generic_finite(fn, r)


# ---------------------------------------------------------------------------------------------
# Composite properties (called as "check.<name>"): a Finding is their failure


def composite_converged_is_identifiable(scenario, trial, echo, max_error_m: float = 5.0):
    """Algorithm 1 must not say ``converged`` far (``max_error_m``) from the truth where the
    Cramér–Rao bound says the position cannot be estimated (PEB = inf)."""
    import irslc

    est = irslc.locate(scenario, echo)
    bound = irslc.crlb(scenario, trial, echo)
    err = float(np.linalg.norm(est.position - trial.ue_position))
    if est.converged and not math.isfinite(bound.peb) and err > max_error_m:
        raise Finding(
            "converged_off_scene",
            f"locate converged {err:.1f} m off the truth while the PEB is {bound.peb!r}"
            f" ({est.reason})",
        )
    return est


# ---------------------------------------------------------------------------------------------
# One call


def is_panic(e: BaseException) -> bool:
    return type(e).__name__ == "PanicException"


def execute(call: Call) -> dict:
    ctx: dict = {}
    try:
        try:
            f = resolve(call.fn)
            args = build(call.args, ctx)
            kwargs = build(call.kwargs, ctx)
        except BaseException as e:  # noqa: BLE001 - the arguments could not be made
            if is_panic(e):
                return {"cls": "panic", "detail": f"(while building the arguments) {e}"}
            if isinstance(e, KeyboardInterrupt):
                raise
            return {"cls": "setup_error", "detail": f"{type(e).__name__}: {e}"[:400]}
        paths = [a for a in args if isinstance(a, str) and a.endswith(".toml")]
        try:
            r = f(*args, **kwargs)
        except Finding as fd:  # a composite check ("check.<name>") failed
            return {"cls": fd.cls, "detail": str(fd)[:600]}
        except BaseException as e:  # noqa: BLE001 - classifying every escape is the point
            if isinstance(e, KeyboardInterrupt):
                raise
            msg = str(e)
            detail = f"{type(e).__name__}: {msg}"[:500]
            if is_panic(e):
                return {"cls": "panic", "detail": detail}
            from irslc import InvalidInputError

            if isinstance(e, OSError) and any(p and p in msg for p in map(str, call.args)):
                return {"cls": "named_error", "detail": detail}  # e.g. a missing TOML file
            if isinstance(e, (InvalidInputError, ValueError, TypeError)) and names_argument(
                msg, argument_names(call, f), paths
            ):
                if "is not an instance of" in msg:  # pyo3's self-contradictory extraction error
                    return {"cls": "unnamed_error", "detail": detail}
                return {"cls": "named_error", "detail": detail}
            tb = traceback.extract_tb(e.__traceback__)
            where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
            return {"cls": "unnamed_error", "detail": detail + where}
        try:
            check_result(call, args, kwargs, r)
        except Finding as fd:
            return {"cls": fd.cls, "detail": str(fd)[:600]}
        except Exception as e:  # noqa: BLE001 - a bug of the checker, not of the package
            tb = traceback.format_exc(limit=-2).replace("\n", " | ")
            return {"cls": "check_error", "detail": f"{type(e).__name__}: {e} {tb}"[:800]}
        return {"cls": "ok", "detail": ""}
    finally:
        for p in ctx.get("_files", []):
            try:
                os.unlink(p)
            except OSError:
                pass


def main() -> None:
    # Move the protocol pipes off fds 0/1; fd 1 becomes stderr (package prints cannot corrupt
    # the protocol).
    # The pipes go to high fds, so that a call opening a small fd number (``open(3)``) cannot
    # reach them; fds 3+ are left closed.
    rfd, wfd = os.dup2(0, 200), os.dup2(1, 201)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    os.dup2(2, 1)
    rin, wout = os.fdopen(rfd, "rb"), os.fdopen(wfd, "wb")
    limit = int(os.environ.get("IRSLC_FUZZ_MEMORY_MB", "4096")) * 2**20
    try:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (ImportError, ValueError, OSError):
        pass
    import irslc  # noqa: F401 - import before signalling ready

    wout.write(b"RDY!")
    wout.flush()
    while True:
        head = rin.read(4)
        if len(head) < 4:
            return
        (n,) = struct.unpack(">I", head)
        call = pickle.loads(rin.read(n))
        try:
            out = execute(call)
        except MemoryError as e:
            out = {"cls": "unnamed_error", "detail": f"MemoryError: {e}"}
        data = pickle.dumps(out)
        wout.write(struct.pack(">I", len(data)) + data)
        wout.flush()


if __name__ == "__main__":
    main()

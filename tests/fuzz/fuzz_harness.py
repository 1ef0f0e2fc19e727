"""The parent side of the subprocess-isolated harness.

One long-lived worker (``fuzz_worker.py``) executes many calls; the parent sends each call over
a pipe and waits for its outcome with a per-call watchdog. When the worker dies (a Rust abort,
a segfault) the call is recorded as ``abort`` (with the signal and the tail of the worker's
stderr, where Rust prints its panic message); when it does not answer in time the worker is
killed and the call is recorded as ``hang``. Either way a fresh worker is started for the next
call.
"""

from __future__ import annotations

import collections
import json
import os
import pickle
import re
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

HERE = os.path.dirname(os.path.abspath(__file__))
WORKER = os.path.join(HERE, "fuzz_worker.py")

#: Outcome classes that are not failures.
PASSING = ("ok", "named_error", "setup_error")
#: Every outcome class, in report order.
CLASSES = (
    "ok",
    "named_error",
    "setup_error",
    "unnamed_error",
    "panic",
    "abort",
    "hang",
    "feasible_but_short",
    "power_out_of_range",
    "bound_inverted",
    "converged_non_finite",
    "converged_off_scene",
    "non_finite_output",
    "check_error",
)


@dataclass
class Outcome:
    fn: str
    cls: str
    detail: str
    repro: str
    seconds: float

    @property
    def failed(self) -> bool:
        return self.cls not in PASSING

    def as_dict(self) -> dict:
        return {
            "fn": self.fn,
            "class": self.cls,
            "detail": self.detail,
            "reproducer": self.repro,
            "seconds": round(self.seconds, 3),
        }


def failures_json() -> str:
    """Where the long profile writes its counts and reproducers."""
    return os.environ.get("IRSLC_FUZZ_FAILURES", os.path.join(HERE, "last_failures.json"))


def default_timeout() -> float:
    return float(os.environ.get("IRSLC_FUZZ_TIMEOUT", "20"))


class Harness:
    """Run calls in an isolated worker; ``run(call)`` returns an :class:`Outcome`."""

    def __init__(self, timeout: float | None = None, startup_timeout: float = 120.0):
        self.timeout = default_timeout() if timeout is None else timeout
        self.startup_timeout = startup_timeout
        self.proc: subprocess.Popen | None = None
        self.stderr_path: str | None = None
        self.restarts = 0
        self.calls = 0

    # -- worker lifecycle --
    def _start(self) -> None:
        fd, self.stderr_path = tempfile.mkstemp(prefix="irslc-fuzz-worker-", suffix=".log")
        env = dict(os.environ)
        env.setdefault("RAYON_NUM_THREADS", os.environ.get("IRSLC_FUZZ_THREADS", "1"))
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env.setdefault("OMP_NUM_THREADS", "1")
        env["RUST_BACKTRACE"] = "0"
        self.proc = subprocess.Popen(
            [sys.executable, "-u", WORKER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=fd,
            env=env,
            cwd=tempfile.gettempdir(),
        )
        os.close(fd)
        if self._read_exact(4, self.startup_timeout) != b"RDY!":
            err = self._stderr_tail()
            self._kill()
            raise RuntimeError(f"fuzz worker did not start: {err}")

    def _kill(self) -> None:
        if self.proc is not None:
            try:
                self.proc.kill()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
            for f in (self.proc.stdin, self.proc.stdout):
                try:
                    f.close()
                except OSError:
                    pass
        self.proc = None
        if self.stderr_path:
            try:
                os.unlink(self.stderr_path)
            except OSError:
                pass
            self.stderr_path = None

    def close(self) -> None:
        self._kill()

    def __enter__(self) -> Harness:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _stderr_tail(self, n: int = 600) -> str:
        if not self.stderr_path:
            return ""
        try:
            with open(self.stderr_path, "rb") as fh:
                fh.seek(0, os.SEEK_END)
                size = fh.tell()
                fh.seek(max(0, size - 4000))
                text = fh.read().decode("utf-8", "replace")
        except OSError:
            return ""
        lines = [ln for ln in text.splitlines() if ln.strip() and "RUST_BACKTRACE" not in ln]
        return " | ".join(lines[-6:])[-n:]

    def _read_exact(self, n: int, timeout: float) -> bytes | None:
        """n bytes from the worker, b"" on EOF, None on timeout."""
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        buf = b""
        deadline = time.monotonic() + timeout
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            r, _, _ = select.select([fd], [], [], left)
            if not r:
                return None
            chunk = os.read(fd, n - len(buf))
            if not chunk:
                return b""
            buf += chunk
        return buf

    # -- one call --
    def run(self, call, timeout: float | None = None) -> Outcome:
        timeout = self.timeout if timeout is None else timeout
        self.calls += 1
        repro = repr(call)
        try:
            payload = pickle.dumps(call)
        except Exception as e:  # noqa: BLE001 - a recipe that cannot cross the pipe
            return Outcome(call.fn, "setup_error", f"unpicklable: {e}", repro, 0.0)
        if self.proc is None or self.proc.poll() is not None:
            self._kill()
            self._start()
        assert self.proc is not None and self.proc.stdin is not None
        t0 = time.monotonic()
        try:
            self.proc.stdin.write(struct.pack(">I", len(payload)) + payload)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            return self._died(call, repro, t0)
        head = self._read_exact(4, timeout)
        if head is None:
            tail = self._stderr_tail()
            self._kill()
            self.restarts += 1
            dt = time.monotonic() - t0
            return Outcome(call.fn, "hang", f"no answer in {timeout:g} s {tail}", repro, dt)
        if len(head) < 4:
            return self._died(call, repro, t0)
        (n,) = struct.unpack(">I", head)
        body = self._read_exact(n, max(timeout, 30.0))
        if not body or len(body) < n:
            return self._died(call, repro, t0)
        out = pickle.loads(body)
        return Outcome(call.fn, out["cls"], out["detail"], repro, time.monotonic() - t0)

    def _died(self, call, repro: str, t0: float) -> Outcome:
        assert self.proc is not None
        try:
            rc = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            rc = None
        tail = self._stderr_tail()
        self._kill()
        self.restarts += 1
        if rc is not None and rc < 0:
            try:
                sig = signal.Signals(-rc).name
            except ValueError:
                sig = str(-rc)
        else:
            sig = f"exit code {rc}"
        return Outcome(
            call.fn, "abort", f"worker died ({sig}): {tail}", repro, time.monotonic() - t0
        )


def signature(detail: str) -> str:
    """A failure message with its numbers and reprs blanked: failures of one kind share it."""
    d = re.sub(r"\[[^\]]*\]|\([^)]*\)", "(…)", detail)
    d = re.sub(r"[-+]?(\d+\.?\d*(e[-+]?\d+)?|\binf\b|\bnan\b)", "#", d)
    return d[:90]


@dataclass
class Tally:
    """Counts by (function, class) and the failures' reproducers."""

    counts: collections.Counter = field(default_factory=collections.Counter)
    failures: list = field(default_factory=list)
    seconds: float = 0.0

    kinds: collections.Counter = field(default_factory=collections.Counter)

    def add(self, o: Outcome, keep_per_kind: int = 3, keep_per_class: int = 200) -> None:
        """Count ``o``; keep its reproducer if it is one of the first ``keep_per_kind`` of its
        kind (function, class, message with the numbers blanked)."""
        self.counts[(o.fn, o.cls)] += 1
        self.seconds += o.seconds
        if not o.failed:
            return
        kind = (o.fn, o.cls, signature(o.detail))
        self.kinds[kind] += 1
        if self.kinds[kind] <= keep_per_kind and self.counts[(o.fn, o.cls)] <= keep_per_class:
            self.failures.append(o)

    def total(self) -> int:
        return sum(self.counts.values())

    def by_class(self) -> dict[str, int]:
        c: collections.Counter = collections.Counter()
        for (_fn, cls), n in self.counts.items():
            c[cls] += n
        return {k: c[k] for k in CLASSES if c[k]} | {k: v for k, v in c.items() if k not in CLASSES}

    def report(self) -> str:
        lines = [f"{self.total()} calls, {self.seconds:.1f} s in the worker"]
        lines.append("by outcome: " + ", ".join(f"{k}={v}" for k, v in self.by_class().items()))
        fns = sorted({fn for fn, _ in self.counts})
        for fn in fns:
            row = {cls: n for (f, cls), n in self.counts.items() if f == fn}
            lines.append(f"  {fn}: " + ", ".join(f"{k}={row[k]}" for k in sorted(row)))
        return "\n".join(lines)

    def write_json(self, path: str) -> None:
        data = {
            "total_calls": self.total(),
            "by_outcome": self.by_class(),
            "by_function": {
                fn: {cls: n for (f, cls), n in self.counts.items() if f == fn}
                for fn in sorted({fn for fn, _ in self.counts})
            },
            "kinds": [
                {"fn": fn, "class": cls, "message": sig, "count": n}
                for (fn, cls, sig), n in sorted(self.kinds.items())
            ],
            "failures": [o.as_dict() for o in self.failures],
        }
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1)

"""Timing helper shared by the benchmark scripts (``scripts/bench_*.py``).

Every comparison goes through :func:`interleaved`: each side is called ``warmup`` times
first (imports, caches, allocator, rerun's start-up), then the sides are timed in
``rounds`` rounds whose order alternates (A, B | B, A | A, B ...), so that drift and the
load of other processes hit every side alike. A round's ratio compares the two sides
timed next to each other; the scripts report, per side, the min and the median over the
rounds, and per ratio the min and the median of the per-round ratios.

:func:`blas_limits` gives every side the same BLAS thread state, :func:`blas_description`
says which BLAS libraries and threads were used, and :class:`MachineLoad` records the
load averages and the CPU time other processes took during a run. The remaining
functions format the printed lines and the Markdown tables in ``data/results/``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gc
import math
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "MachineLoad",
    "Ratio",
    "Timings",
    "add_timing_args",
    "blas_description",
    "blas_limits",
    "command_line",
    "finish_args",
    "fmt_seconds",
    "interleaved",
    "markdown_header",
    "print_header",
    "resolve_threads",
    "write_markdown",
]

RESULTS = Path(__file__).resolve().parents[1] / "data" / "results"


# --------------------------------------------------------------------------- timing
@dataclass(frozen=True)
class Ratio:
    """Per-round ratio ``numerator time / denominator time`` of two sides timed in the same rounds."""

    numerator: str
    denominator: str
    per_round: np.ndarray

    @property
    def min(self) -> float:
        return float(np.min(self.per_round))

    @property
    def median(self) -> float:
        return float(np.median(self.per_round))

    @property
    def meaning(self) -> str:
        return f"{self.numerator} time / {self.denominator} time"

    def rounds_text(self, digits: int = 2) -> str:
        """The per-round ratios in the order run, comma-separated."""
        return ", ".join(f"{r:.{digits}f}" for r in self.per_round)

    def line(self, digits: int = 2) -> str:
        """``num / den = min a, median b (per round: ...)``: what the ratio means is in the line."""
        rounds = self.rounds_text(digits)
        return f"{self.meaning}: min {self.min:.{digits}f}, median {self.median:.{digits}f} (per round: {rounds})"


@dataclass(frozen=True)
class Timings:
    """Seconds per call of each side in each round (``seconds[name][r]``), in the order run."""

    seconds: dict[str, np.ndarray]
    number: dict[str, int]
    warmup: int
    order: list[list[str]] = field(repr=False)

    @property
    def names(self) -> list[str]:
        return list(self.seconds)

    @property
    def rounds(self) -> int:
        return len(next(iter(self.seconds.values())))

    def min(self, name: str) -> float:
        return float(np.min(self.seconds[name]))

    def median(self, name: str) -> float:
        return float(np.median(self.seconds[name]))

    def ratio(self, numerator: str, denominator: str) -> Ratio:
        """Per-round ``numerator / denominator``: each round's two times were taken next to each other."""
        return Ratio(numerator, denominator, self.seconds[numerator] / self.seconds[denominator])

    def side_line(self, name: str, label: str | None = None) -> str:
        calls = f", {self.number[name]} calls per round" if self.number[name] > 1 else ""
        return (
            f"{label or name}: min {fmt_seconds(self.min(name))}, median {fmt_seconds(self.median(name))}"
            f" per call ({self.rounds} round{'s' if self.rounds != 1 else ''}{calls})"
        )


def _time_calls(fn: Callable[[], object], number: int) -> float:
    gc.collect()  # outside the timed region: a collection left over from the other side is not charged here
    start = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - start) / number


def interleaved(
    sides: Mapping[str, Callable[[], object]],
    rounds: int,
    warmup: int = 1,
    *,
    number: int | Mapping[str, int] | None = None,
    min_sample: float = 0.05,
) -> Timings:
    """Time ``sides`` in interleaved rounds after warming each up.

    Parameters
    ----------
    sides : mapping name -> callable
        The code to time, each called without arguments (insertion order is round 1's order).
    rounds : int
        Timed rounds. Round ``r`` runs the sides in the given order when ``r`` is even and in
        reverse order when it is odd: A, B | B, A | A, B ...
    warmup : int
        Untimed calls of every side before the first round (at least one is made when
        ``number`` is calibrated).
    number : int or mapping, optional
        Calls per timed sample (the sample is their mean). By default it is calibrated per
        side from the last warm-up call so that a sample lasts at least ``min_sample``
        seconds (1 for anything slower), which keeps millisecond calls above timer noise.
    min_sample : float
        Target duration of one sample when ``number`` is calibrated.

    Returns
    -------
    Timings
        Seconds per call, shape (rounds,) per side.
    """
    names = list(sides)
    if not names:
        raise ValueError("interleaved: no sides to time")
    rounds = max(1, int(rounds))
    calls: dict[str, int] = {}
    for name in names:
        fn = sides[name]
        for _ in range(max(0, warmup - 1)):
            fn()
        if isinstance(number, Mapping):
            calls[name] = int(number[name])
            if warmup > 0:
                fn()
        elif number is not None:
            calls[name] = int(number)
            if warmup > 0:
                fn()
        else:  # the last warm-up call calibrates
            start = time.perf_counter()
            fn()
            t = time.perf_counter() - start
            calls[name] = max(1, math.ceil(min_sample / t)) if t > 0 else 1000
    seconds = {name: np.empty(rounds) for name in names}
    order = []
    for r in range(rounds):
        this = names if r % 2 == 0 else names[::-1]
        order.append(list(this))
        for name in this:
            seconds[name][r] = _time_calls(sides[name], calls[name])
    return Timings(seconds, calls, warmup, order)


def fmt_seconds(t: float) -> str:
    if t >= 1.0:
        return f"{t:.2f} s"
    if t >= 1e-3:
        return f"{1e3 * t:.1f} ms" if t >= 0.01 else f"{1e3 * t:.2f} ms"
    return f"{1e6 * t:.1f} µs"


# --------------------------------------------------------------------------- threads
def resolve_threads(value: str, n: int | None = None) -> int:
    """BLAS threads from ``--blas-threads``: an integer, or ``auto`` for the package's own choice.

    ``auto`` is what :func:`mocap_gpdm.model.linalg.blas_threads_for` does in the fits: one
    thread for matrices smaller than ``SMALL_MATRIX``, all cores from there on (``n=None``:
    one thread).
    """
    if value != "auto":
        return max(1, int(value))
    from mocap_gpdm.model.linalg import SMALL_MATRIX

    if n is not None and n >= SMALL_MATRIX:
        return os.cpu_count() or 1
    return 1


def blas_limits(threads: int):
    """Context giving every BLAS library loaded (numpy's and scipy's OpenBLAS) ``threads`` threads."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=int(threads), user_api="blas")


def blas_description() -> str:
    """The BLAS libraries loaded now and their current thread counts (call it inside the limits)."""
    from threadpoolctl import threadpool_info

    parts = []
    for info in threadpool_info():
        if info.get("user_api") != "blas":
            continue
        owner = Path(info.get("filepath", "")).parent.name.replace(".libs", "") or "?"
        parts.append(
            f"{info.get('internal_api')} {info.get('version')} ({owner}'s, {info.get('architecture', '?')}) "
            f"{info.get('num_threads')} thread{'s' if info.get('num_threads') != 1 else ''}"
        )
    return "; ".join(parts) or "no BLAS loaded"


# --------------------------------------------------------------------------- load
def _cpu_jiffies() -> tuple[int, int] | None:
    """(busy, steal) clock ticks of all CPUs since boot, from ``/proc/stat``."""
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            fields = fh.readline().split()
    except OSError:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields[1:9])
    return user + nice + system + irq + softirq, steal


def _own_cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class MachineLoad:
    """Load averages before and after a run, and the CPU other processes used during it.

    ``os.getloadavg()`` lags (the 1-minute figure decays over minutes) and counts this
    benchmark too (one or two runnable threads while it runs), so the note also gives the
    CPU time of everything else: all busy CPU time the kernel counted (``/proc/stat``)
    minus this process's own, over the wall time, and the hypervisor's steal time. The
    machine counts as otherwise idle when both stay under 0.1 cores.
    """

    def __enter__(self) -> MachineLoad:
        self.before = os.getloadavg()
        self._jiffies0, self._own0, self._wall0 = _cpu_jiffies(), _own_cpu(), time.perf_counter()
        self.after: tuple[float, float, float] | None = None
        return self

    def __exit__(self, *exc) -> None:
        self.after = os.getloadavg()
        jiffies, own, wall = _cpu_jiffies(), _own_cpu(), time.perf_counter()
        self.wall = wall - self._wall0
        self.other_cores = self.steal_cores = None
        if jiffies is not None and self._jiffies0 is not None and self.wall > 0:
            hz = os.sysconf("SC_CLK_TCK")
            busy, steal = (jiffies[0] - self._jiffies0[0]) / hz, (jiffies[1] - self._jiffies0[1]) / hz
            self.other_cores = max(0.0, (busy - (own - self._own0)) / self.wall)
            self.steal_cores = steal / self.wall
        self.own_cores = (own - self._own0) / self.wall if self.wall > 0 else 0.0

    @staticmethod
    def _fmt(load: tuple[float, float, float] | None) -> str:
        return "-" if load is None else " / ".join(f"{v:.2f}" for v in load)

    @property
    def idle(self) -> bool | None:
        if self.other_cores is None:
            return None
        return self.other_cores < 0.1 and (self.steal_cores or 0.0) < 0.1

    def note(self) -> str:
        other = (
            "unknown (no /proc/stat)"
            if self.other_cores is None
            else f"{self.other_cores:.2f} of {os.cpu_count()} cores on average (hypervisor steal "
            f"{self.steal_cores:.2f} cores)"
        )
        verdict = {True: "the machine was otherwise idle", False: "the machine was NOT otherwise idle",
                   None: "idle or not: unknown"}[self.idle]  # fmt: skip
        return (
            f"load average (1 / 5 / 15 min) before {self._fmt(self.before)}, after {self._fmt(self.after)}; "
            f"during the {self.wall:.0f} s run this benchmark used {self.own_cores:.2f} cores and other "
            f"processes {other}: {verdict}"
        )


# --------------------------------------------------------------------------- output
def add_timing_args(parser: argparse.ArgumentParser, name: str, rounds: int, quick_rounds: int = 3) -> None:
    """The options every benchmark shares: rounds, warm-up, BLAS threads, quick mode and the table file."""
    parser.add_argument(
        "--rounds",
        "--repeat",
        type=int,
        help=f"timed rounds per comparison (default {rounds}, quick {quick_rounds}; --repeat is the old name)",
    )
    parser.add_argument("--warmup", type=int, default=1, help="untimed calls of each side first (default 1)")
    parser.add_argument(
        "--blas-threads", default="auto",
        help="BLAS threads for every side, an integer or 'auto' (default: the package's own choice, "
             "one thread below 2048×2048 matrices, all cores above)",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="small sizes and few rounds: a check that it runs")
    parser.add_argument(
        "--markdown", type=Path,
        help=f"write the table here (default data/results/bench_{name}.md for a full run, nothing with --quick)",
    )  # fmt: skip
    parser.set_defaults(_bench_name=name, _rounds_default=rounds, _quick_rounds=quick_rounds)


def finish_args(args: argparse.Namespace) -> argparse.Namespace:
    """Fill the defaults that depend on ``--quick``."""
    if args.rounds is None:
        args.rounds = args._quick_rounds if args.quick else args._rounds_default
    if args.markdown is None and not args.quick:
        args.markdown = RESULTS / f"bench_{args._bench_name}.md"
    return args


def command_line(script: str, argv: Sequence[str] | None = None) -> str:
    """The command that ran ``scripts/<script>`` with ``argv`` (default ``sys.argv[1:]``), with its niceness."""
    args = sys.argv[1:] if argv is None else list(argv)
    niceness = os.nice(0)
    prefix = [f"nice -n {niceness}"] if niceness else []
    return " ".join([*prefix, "python", f"scripts/{script}", *map(shlex.quote, args)])


def cpu_model() -> str:
    """The processor's name (Linux's ``/proc/cpuinfo``, else ``platform.processor()``): machines of one
    kind differ in it, and with it in their BLAS kernels and timings."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown processor"


def machine_description() -> str:
    import numpy

    return (
        f"{platform.machine()} ({cpu_model()}), {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {numpy.__version__}"
    )


def code_description() -> str:
    """The commit of the mocap_gpdm being measured, and whether its package files differ from it."""
    import subprocess

    import mocap_gpdm

    pkg = Path(mocap_gpdm.__file__).resolve().parent

    def git(*cmd: str) -> str:
        return subprocess.run(["git", "-C", str(pkg), *cmd], capture_output=True, text=True, check=True).stdout

    try:
        commit = git("rev-parse", "--short=10", "HEAD").strip()
        dirty = [line for line in git("status", "--porcelain", "--", ".").splitlines() if line.strip()]
    except (OSError, subprocess.CalledProcessError):
        return f"mocap_gpdm from {pkg} (not a git checkout)"
    state = "package files as committed" if not dirty else f"{len(dirty)} package files with uncommitted changes"
    return f"mocap_gpdm at commit {commit} ({state})"


def print_header(title: str, threads: str) -> None:
    print(title)
    print(f"machine: {machine_description()}")
    print(f"code: {code_description()}")
    print(f"BLAS: {threads}")
    print(f"load average before (1 / 5 / 15 min): {MachineLoad._fmt(os.getloadavg())}")


def markdown_header(
    title: str, command: str, blas: str, load: MachineLoad, warmup: int, extra: Sequence[str] = ()
) -> list[str]:
    """Title, command, date, machine, BLAS threads and the load note of a results table."""
    now = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    lines = [
        f"# {title}",
        "",
        f"Command: `{command}`",
        "",
        f"Date: {now}. Machine: {machine_description()}. Code: {code_description()}.",
        "",
        f"BLAS (the same limits for every side): {blas}.",
        "",
        f"Load during the run: {load.note()}.",
        "",
        f"Method: each side is called {warmup} time{'s' if warmup != 1 else ''} untimed (warm-up), "
        "then the sides are timed in "
        "interleaved rounds (A, B | B, A | ...); per side the min and the median over the rounds, "
        "per ratio the min and the median of the per-round ratios (the two sides of a round ran "
        "next to each other).",
    ]
    if extra:
        lines += ["", *extra]
    return lines + [""]


def write_markdown(path: Path | None, lines: Sequence[str]) -> None:
    if path is None:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines).rstrip("\n") + "\n", encoding="utf-8")
    os.replace(tmp, path)
    print(f"wrote {path}")

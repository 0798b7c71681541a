"""Seeded fuzz campaign of the mocap readers on mutants of the real clips.

For each format (BVH including the Xia walks, AMC with its ASF, C3D, and MCAP files
written by ``mocap_gpdm.io.save_mcap`` from every real clip) ``--per-format`` mutants
(default 10,000) are made by the mutations of ``tests/io/fuzzing.py`` — truncations,
byte and bit flips, dropped and duplicated tokens, lines and byte spans, numeric
tokens replaced by huge or odd values, header-count edits, and for MCAP metadata and
frame-message edits written back with valid CRCs — and each is loaded with
``load_clip`` and posed with ``joint_positions`` in a pool of worker processes.

Measured per mutant: the outcome (a clip, ``MocapFormatError``, or any other
exception: a bug), whether a loaded clip has non-finite joint positions (NaN is
allowed only in frames with missing values), the wall time of load + pose, and the
worker's peak resident memory during the case (``VmHWM`` after resetting it through
``/proc/self/clear_refs``; it includes the worker's own ~100 MB). Limits: 1 GiB and
10 s per case; ``RLIMIT_AS`` caps each worker at 3 GiB of address space so that a
runaway case raises ``MemoryError`` (counted over memory) instead of hurting the
machine, and a 60 s alarm interrupts a hung case (counted over time).

Writes ``OUT/results.json`` and ``OUT/results.md`` (default ``data/results/fuzz``).

Usage::

    nice python scripts/fuzz_readers.py [--per-format 10000] [--seed 1] [--workers 2] [--out DIR]
    python scripts/fuzz_readers.py --quick          # 200 mutants per format, to try it out
"""

from __future__ import annotations

import os

# One BLAS thread per worker, set before numpy is imported here or in the spawned workers.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import Counter, defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.io.fuzzing import FORMATS, Case, Outcome, Source, cases, kinds_of, make_mcap_sources, real_sources, run_case  # noqa: E402

#: Per-case limits that the campaign reports against.
MEMORY_LIMIT_MB = 1024.0
TIME_LIMIT_S = 10.0
#: Guards of the workers: address space, and an alarm for a hung case.
ADDRESS_SPACE_BYTES = 3 * 2**30
HARD_TIME_S = 60
#: Examples of each problem kept in results.json.
EXAMPLES = 25

_STATE: dict = {}


class _Hung(Exception):
    """A case that did not finish within HARD_TIME_S."""


# ----------------------------------------------------------------------------- worker
def _init_worker(sources: dict[str, list[Source]], scratch: str) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_BYTES, ADDRESS_SPACE_BYTES))

    def alarm(signum, frame):
        raise _Hung(f"no answer within {HARD_TIME_S} s")

    signal.signal(signal.SIGALRM, alarm)
    folder = Path(tempfile.mkdtemp(prefix=f"w{os.getpid()}-", dir=scratch))
    _STATE.update(sources=sources, folder=folder)


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # resets VmHWM to the current RSS (Linux >= 4.0)


def _baseline_mb() -> float:
    """A worker's resident memory once the readers are imported (what every case starts from)."""
    import mocap_gpdm.io.c3d  # noqa: F401
    import mocap_gpdm.io.mcap  # noqa: F401
    import mocap_gpdm.kinematics  # noqa: F401

    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))


def _peak_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")  # pragma: no cover - not Linux


def _work(case: Case) -> dict:
    source = _STATE["sources"][case.format][case.index]
    folder: Path = _STATE["folder"]
    for old in folder.iterdir():
        old.unlink()
    _reset_peak()
    signal.alarm(HARD_TIME_S)
    try:
        result = run_case(source, case, folder)
    except _Hung as exc:  # raised by the alarm outside the load itself (writing the mutant)
        result = Outcome("other", f"_Hung: {exc}", False, float(HARD_TIME_S))
    finally:
        signal.alarm(0)
    peak = _peak_mb()
    return {
        "format": case.format, "source": source.name, "kind": case.kind, "seed": case.seed,
        "outcome": result.outcome, "error": result.error, "non_finite": result.non_finite,
        "seconds": round(result.seconds, 4), "peak_mb": round(peak, 1),
        "over_memory": peak > MEMORY_LIMIT_MB or result.error.startswith("MemoryError"),
        "over_time": result.seconds > TIME_LIMIT_S or result.error.startswith("_Hung"),
    }  # fmt: skip


# ----------------------------------------------------------------------------- summary
def _summary(rows: list[dict]) -> dict:
    """Counts and extremes of a list of case rows."""
    outcomes = Counter(r["outcome"] for r in rows)
    return {
        "mutants": len(rows),
        "loaded": outcomes["loaded"],
        "MocapFormatError": outcomes["MocapFormatError"],
        "other_exceptions": outcomes["other"],
        "non_finite": sum(r["non_finite"] for r in rows),
        "over_memory": sum(r["over_memory"] for r in rows),
        "over_time": sum(r["over_time"] for r in rows),
        "max_seconds": max((r["seconds"] for r in rows), default=0.0),
        "max_mb": max((r["peak_mb"] for r in rows), default=0.0),
    }


def _case_ref(r: dict) -> dict:
    keep = ("source", "kind", "seed", "outcome", "error", "seconds", "peak_mb")
    return {k: r[k] for k in keep}


def _report(rows: list[dict], args, command: str, seconds: float, baseline_mb: float) -> dict:
    by_format: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_format[r["format"]].append(r)
    formats = {}
    for fmt in args.formats:
        fr = by_format[fmt]
        kinds = {k: _summary([r for r in fr if r["kind"] == k]) for k in kinds_of(fmt)}
        sources = {s: _summary([r for r in fr if r["source"] == s]) for s in sorted({r["source"] for r in fr})}
        problems = [r for r in fr if r["outcome"] == "other" or r["non_finite"] or r["over_memory"] or r["over_time"]]
        formats[fmt] = {
            **_summary(fr),
            "by_kind": kinds,
            "by_source": sources,
            "problems": [_case_ref(r) for r in problems[:EXAMPLES]],
            "slowest": [_case_ref(r) for r in sorted(fr, key=lambda r: -r["seconds"])[:5]],
            "largest": [_case_ref(r) for r in sorted(fr, key=lambda r: -r["peak_mb"])[:5]],
            "errors_by_message": Counter(
                r["error"].split(":", 1)[0] for r in fr if r["outcome"] == "other"
            ).most_common(),
        }
    import c3d
    import mcap
    import numpy as np

    return {
        "command": command,
        "seed": args.seed,
        "per_format": args.per_format,
        "workers": args.workers,
        "limits": {"memory_mb": MEMORY_LIMIT_MB, "seconds": TIME_LIMIT_S, "address_space_bytes": ADDRESS_SPACE_BYTES},
        "worker_baseline_mb": round(baseline_mb, 1),
        "wall_seconds": round(seconds, 1),
        "environment": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "mcap": mcap.__version__,
            "c3d": getattr(c3d, "__version__", "?"),
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
        },  # fmt: skip
        "formats": formats,
    }


def _markdown(report: dict) -> str:
    cols = ("mutants", "loaded", "MocapFormatError", "other_exceptions", "non_finite", "over_memory", "over_time",
            "max_seconds", "max_mb")  # fmt: skip
    head = ("format", "mutants", "loaded", "MocapFormatError", "other exceptions", "non-finite", "over 1 GiB",
            "over 10 s", "max s", "max MB")  # fmt: skip

    def row(name: str, s: dict) -> str:
        cells = [f"{s[c]:.3f}" if c == "max_seconds" else f"{s[c]:.0f}" if c == "max_mb" else str(s[c]) for c in cols]
        return "| " + " | ".join([name, *cells]) + " |"

    lines = [
        "# Fuzz campaign of the mocap readers",
        "",
        "Mutants of the real clips (BVH incl. the Xia walks, AMC+ASF, C3D, and MCAP files written from every",
        "real clip), each loaded with `load_clip` and posed with `joint_positions` in a worker process.",
        "Made by `scripts/fuzz_readers.py` with the mutations of `tests/io/fuzzing.py`.",
        "",
        f"Command: `{report['command'].strip()}`  ",
        f"Seed: {report['seed']}; {report['workers']} workers; {report['wall_seconds']:.0f} s wall time; "
        f"Python {report['environment']['python']}, numpy {report['environment']['numpy']}, "
        f"mcap {report['environment']['mcap']}.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *[row(fmt, s) for fmt, s in report["formats"].items()],
        "",
        "*Other exceptions* are any exception but `MocapFormatError` (must be 0), *non-finite* a loaded clip",
        "with infinite joint positions or NaN ones in a frame without missing values (must be 0). *max MB* is",
        "the worker's peak resident memory during a case (`VmHWM`, reset before each case); it includes the",
        f"{report['worker_baseline_mb']:.0f} MB a worker holds with the readers imported. *max s* is the wall time",
        "of load + pose, on a machine shared with other jobs. The limits are 1 GiB and 10 s per mutant;",
        "RuntimeWarnings (overflow, invalid values) count as exceptions.",
        "",
    ]
    for fmt, s in report["formats"].items():
        lines += [f"## {fmt}", "", "| kind | " + " | ".join(head[1:]) + " |", "|" + "---|" * len(head)]
        lines += [row(kind, ks) for kind, ks in s["by_kind"].items()]
        lines += ["", f"Sources: {len(s['by_source'])} ({', '.join(s['by_source'])}).", ""]
        if s["problems"]:
            lines += ["Problems:", ""]
            lines += [
                f"- {p['source']} `{p['kind']}` seed {p['seed']}: {p['outcome']} {p['error']}" for p in s["problems"]
            ]
            lines.append("")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=os.environ.get("MOCAP_GPDM_DATA"),
                        help="the shared mocap folder (default $MOCAP_GPDM_DATA)")  # fmt: skip
    parser.add_argument("--per-format", type=int, default=10_000, help="mutants per format (default 10000)")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (default 1)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--formats", default=",".join(FORMATS), help=f"comma-separated subset of {','.join(FORMATS)}")
    parser.add_argument("--out", type=Path, default=ROOT / "data" / "results" / "fuzz", help="result folder")
    parser.add_argument("--quick", action="store_true", help="200 mutants per format (a trial run)")
    args = parser.parse_args(argv)
    if args.data is None or not Path(args.data).is_dir():
        parser.error("--data: give the shared mocap folder (or set MOCAP_GPDM_DATA)")
    args.formats = [f for f in args.formats.split(",") if f]
    unknown = sorted(set(args.formats) - set(FORMATS))
    if unknown:
        parser.error(f"--formats: unknown {unknown}; choose from {', '.join(FORMATS)}")
    if args.quick:
        args.per_format = 200
    command = "python scripts/fuzz_readers.py " + shlex.join(argv if argv is not None else sys.argv[1:])

    scratch = Path(tempfile.mkdtemp(prefix="fuzz-readers-"))
    try:
        sources = real_sources(Path(args.data))
        if "mcap" in args.formats:
            print("writing MCAP files from the real clips ...", file=sys.stderr, flush=True)
            sources["mcap"] = make_mcap_sources(Path(args.data), scratch / "mcap")
        todo = [c for fmt in args.formats for c in cases(fmt, len(sources[fmt]), args.per_format, args.seed)]
        ctx = mp.get_context("spawn")  # clean workers: nothing inherited that would count in their memory
        rows: list[dict] = []
        start = time.perf_counter()
        with ctx.Pool(args.workers, initializer=_init_worker, initargs=(sources, str(scratch))) as pool:
            baseline = pool.apply(_baseline_mb)
            results = pool.imap_unordered(_work, todo)  # chunksize 1: only then does next() take a timeout
            for k in range(len(todo)):
                rows.append(results.next(timeout=HARD_TIME_S + 120))
                if (k + 1) % 2000 == 0 or k + 1 == len(todo):
                    bad = sum(r["outcome"] == "other" or r["non_finite"] for r in rows)
                    print(f"{k + 1}/{len(todo)} mutants, {bad} problems, {time.perf_counter() - start:.0f} s",
                          file=sys.stderr, flush=True)  # fmt: skip
        report = _report(rows, args, command, time.perf_counter() - start, baseline)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.out / "results.md").write_text(_markdown(report))
    print(_markdown(report).split("\n## ")[0])
    failed = sum(s["other_exceptions"] + s["non_finite"] + s["over_memory"] + s["over_time"]
                 for s in report["formats"].values())  # fmt: skip
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

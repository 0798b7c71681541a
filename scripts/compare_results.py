"""Compare two runs of a result-writing script number by number: a refactoring must not move them.

Reads two ``results.json`` files (of ``scripts/evaluate_gpdm.py`` or
``scripts/reproduce_paper.py``), pairs their rows by their identifying fields, and
compares every other number (timings excepted: ``seconds``, ``fit_seconds``, and the
metadata) with a relative tolerance. Prints the largest relative difference per field and
exits 1 when any exceeds ``--rtol`` (default 1e-9), or when the rows differ.

Run ``python scripts/compare_results.py BEFORE/results.json AFTER/results.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

#: fields that name a row rather than measure it
KEYS = ("experiment", "truth", "model", "c", "n", "seed", "clip", "latent", "kernel")
#: fields that are wall times: they always differ
TIMINGS = {"seconds", "fit_seconds"}


def rows_of(path: Path) -> list[dict]:
    data = json.loads(path.read_text(encoding="utf-8"))
    return data["fits"] if isinstance(data, dict) else data


def numbers(value, prefix: str = "") -> dict[str, float]:
    """Every number inside ``value`` (nested dicts and lists), by a dotted path."""
    if isinstance(value, bool):
        return {prefix: float(value)}
    if isinstance(value, (int, float)):
        return {prefix: float(value)}
    if isinstance(value, dict):
        out: dict[str, float] = {}
        for k, v in value.items():
            if k not in TIMINGS:
                out.update(numbers(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(value, list):
        out = {}
        for i, v in enumerate(value):
            out.update(numbers(v, f"{prefix}[{i}]"))
        return out
    return {}


def relative(a: float, b: float) -> float:
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--rtol", type=float, default=1e-9)
    args = p.parse_args(argv)
    before = {tuple(r.get(k) for k in KEYS): r for r in rows_of(args.before)}
    after = {tuple(r.get(k) for k in KEYS): r for r in rows_of(args.after)}
    if set(before) != set(after):
        print(f"the rows differ: only before {sorted(set(before) - set(after))}, only after "
              f"{sorted(set(after) - set(before))}")  # fmt: skip
        return 1
    worst: dict[str, float] = {}
    strings_differ = []
    for key, row in before.items():
        if set(row) != set(after[key]):
            print(f"{key}: the fields differ: {sorted(set(row) ^ set(after[key]))}")
            return 1
        for name in row:
            if name in TIMINGS:
                continue
            a, b = numbers(row[name]), numbers(after[key][name])
            if set(a) != set(b):
                print(f"{key}: {name} differs in structure")
                return 1
            for field, value in a.items():
                worst[name] = max(worst.get(name, 0.0), relative(value, b[field]))
        for field in row:
            if isinstance(row[field], str) and row[field] != after[key][field] and field not in ("message",):
                strings_differ.append((key, field))
    print(f"{len(before)} rows of {args.before} and {args.after}; largest relative difference per field:")
    for name, value in sorted(worst.items()):
        print(f"  {name:32s} {value:.2e}{'  > rtol' if value > args.rtol else ''}")
    for key, field in strings_differ:
        print(f"  {key}: {field} differs")
    bad = [n for n, v in worst.items() if v > args.rtol] or strings_differ
    print("same within rtol" if not bad else f"DIFFERENT (rtol {args.rtol:g})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

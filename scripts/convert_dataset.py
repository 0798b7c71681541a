"""Convert a dataset (folders or files of BVH, ASF/AMC, C3D) to several formats in one go.

For every format of ``--to`` (comma-separated: mcap, rrd, bvh, npz, parquet) the clips go to
``OUT/<format>/`` with the inputs' folder layout (``mocap_gpdm.convert``; ``--scheduler dask``
or ``tcp://HOST:PORT`` runs the files on Dask): all cores,
up-to-date outputs skipped, atomic writes, failures reported per file without stopping
the others. ``--report FILE`` writes what happened to every file as JSON.

Run ``python scripts/convert_dataset.py ../shared/data/mocap --to mcap,npz --out converted``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mocap_gpdm.atomic import atomic_write_text
from mocap_gpdm.convert import FORMATS, convert_files, plan_conversion


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT")
    p.add_argument("--to", default="mcap", help=f"comma-separated formats from {', '.join(FORMATS)} (default mcap)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--jobs", type=int, help="processes (default: all cores)")
    p.add_argument("--skeleton", type=Path, help="ASF skeleton for every AMC (default: found next to each)")
    p.add_argument("--force", action="store_true", help="convert even when outputs are up to date")
    p.add_argument("--report", type=Path, help="write a JSON report of every file")
    p.add_argument("--scheduler", default="processes",
                   help="processes (default), dask (a local cluster of --jobs workers) or tcp://HOST:PORT")  # fmt: skip
    args = p.parse_args(argv)
    formats = [f for f in args.to.split(",") if f]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        p.error(f"--to: unknown {bad}; choose from {', '.join(FORMATS)}")
    rows, failed = [], 0
    for to in formats:
        try:
            pairs = plan_conversion(args.inputs, to, args.out / to)
        except ValueError as exc:
            p.error(str(exc))
        start = time.perf_counter()
        results = convert_files(pairs, to, jobs=args.jobs, skeleton=args.skeleton, force=args.force,
                                scheduler=args.scheduler)  # fmt: skip
        seconds = time.perf_counter() - start
        counts = {s: sum(r.status == s for r in results) for s in ("written", "skipped", "failed")}
        print(f"{to:>4}: {len(results)} files in {seconds:.1f} s: {counts['written']} written, "
              f"{counts['skipped']} up to date, {counts['failed']} failed")  # fmt: skip
        for r in results:
            if r.status == "failed":
                print(f"      failed: {r.source}: {r.message}", file=sys.stderr)
        failed += counts["failed"]
        rows += [{"format": to, "source": str(r.source), "target": str(r.target), "status": r.status,
                  "message": r.message} for r in results]  # fmt: skip
    if args.report:
        atomic_write_text(args.report, json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.report}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

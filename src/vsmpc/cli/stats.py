"""``vsmpc stats SWEEP_DIR [SWEEP_DIR2] --pair CELL_A CELL_B``: two cells on the same seeds (:mod:`vsmpc.paired`).

Pairs the runs of CELL_A and CELL_B by seed (the seeds both ran to the end; the others are named
and left out) and prints, on those pairs: strict, held and success counts with 95 % Wilson
intervals and McNemar's exact test; the median camera path and worst tracking error of each cell,
the median paired difference A − B and Wilcoxon's signed-rank test. With two folders, CELL_A is a
cell of SWEEP_DIR and CELL_B one of SWEEP_DIR2 (e.g. a baseline controller's sweep against an MPC
sweep on the same scenario and seeds).

A cell is named by comma-separated FIELD=VALUE items (the sweep's parameters: horizon, solver,
controller, or a --set field, by its full name or its last or first dotted part:
selection=lookahead,search=true; estimator=kalman) or by bare values (lookahead). Without
--pair, a sweep of exactly two cells pairs them, and two sweeps of one cell each pair those.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EPILOG = """examples:
  vsmpc sweep paper --seeds 0:200 --selection paper,lookahead --out runs/sel
  vsmpc stats runs/sel --pair selection=paper selection=lookahead
  vsmpc sweep paper --seeds 0:200 --controller round-robin --out runs/rr
  vsmpc stats runs/rr runs/sel --pair round-robin lookahead --json
"""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    p = sub.add_parser(
        "stats",
        help="paired tests between two cells on the same seeds: McNemar (strict, held, success), Wilcoxon",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("sweep_dir", type=Path, metavar="SWEEP_DIR", help="a folder written by vsmpc sweep")
    p.add_argument(
        "sweep_dir2", type=Path, nargs="?", metavar="SWEEP_DIR2", help="a second sweep folder, which holds CELL_B"
    )
    p.add_argument(
        "--pair",
        nargs=2,
        metavar=("CELL_A", "CELL_B"),
        default=None,
        help="the two cells, e.g. selection=paper selection=lookahead (FIELD=VALUE,...; see above)",
    )
    p.add_argument("--json", action="store_true", help="print the statistics as one JSON object")
    p.set_defaults(func=cmd_stats)


def cmd_stats(args: argparse.Namespace) -> int:
    from vsmpc.paired import compare_sweeps, differences, read_sweep

    sweep_a = read_sweep(args.sweep_dir, "SWEEP_DIR")
    sweep_b = None if args.sweep_dir2 is None else read_sweep(args.sweep_dir2, "SWEEP_DIR2")
    cell_a, cell_b = args.pair if args.pair is not None else (None, None)
    result = compare_sweeps(sweep_a, cell_a, sweep_b, cell_b)
    if sweep_b is not None:
        for line in differences(sweep_a, sweep_b):
            print(f"warning: {line}: runs of the same seed are not paired runs of one setting", file=sys.stderr)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, allow_nan=False))
    else:
        print(result.format())
    return 0

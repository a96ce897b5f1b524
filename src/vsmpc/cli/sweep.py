"""Subcommand ``vsmpc sweep``: Monte Carlo over seeds × parameters, resumable, on a pool or Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vsmpc.cli.common import add_engine_argument, add_scenario_argument, load_any_scenario
from vsmpc.fleet.scenario import FleetScenario

EPILOG = """\
examples:
  vsmpc sweep --seeds 0:500 --horizon 1,5,10,15,22,30 --out runs/sweep-horizon
  vsmpc sweep --seeds 0:100 --horizon 22 --set robots.0.sigma=0.05,0.09,0.12 --out runs/sweep-sigma
  vsmpc sweep --seeds 0:20 --horizon 1,22 --solver cobyla --timeout 120 --out runs/sweep-cobyla
  vsmpc sweep --seeds 0:500 --horizon 22 --scheduler tcp://10.0.0.5:8786 --out runs/sweep-dask
  vsmpc sweep two-uavs --seeds 0:100 --set controller.selection=paper,lookahead --out runs/sweep-fleet

Interrupt it at any time (Ctrl-C, kill -9): the same command resumes it, skipping finished runs.
DIR holds sweep.json (settings), results.jsonl (one row per run), summary.csv, rates.png.
A fleet file sweeps its [[cameras]] and [[landmarks]] fields too (cameras.1.sigma, landmarks.0.position.0);
controller.selection is its assignment (paper, lookahead, round-robin, greedy), --solver dp or qp.
"""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    from vsmpc.plugins import BACKENDS, CONTROLLERS, DEFAULT_SOLVER, ESTIMATORS, SELECTIONS

    p = sub.add_parser(
        "sweep",
        help="Monte Carlo sweep over seeds x parameters: rates with 95%% Wilson intervals",
        description="Run every cell (product of the parameter values) with every seed; the same seed gives "
        "the same noise in every cell. Each finished run is appended to DIR/results.jsonl; "
        "running the same command again resumes. Prints and writes a summary per cell.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_argument(p)
    p.add_argument(
        "--seeds",
        required=True,
        metavar="SEEDS",
        help="seeds: START:STOP (STOP excluded), a list 0,3,7, or both (0:100,200:300)",
    )
    p.add_argument(
        "--horizon",
        default=None,
        metavar="N[,N...]",
        help="horizons to sweep, integers >= 1 or 'auto' (default: the scenario's)",
    )
    p.add_argument(
        "--solver",
        default=None,
        metavar="S[,S...]",
        help=f"solvers to sweep: {', '.join(BACKENDS.names())} (default: {DEFAULT_SOLVER}, or qp for the "
        f"models {DEFAULT_SOLVER} cannot fly)",
    )
    p.add_argument(
        "--controller",
        default="mpc",
        metavar="C[,C...]",
        help=f"camera controllers to compare: {', '.join(CONTROLLERS.names())} (default: mpc)",
    )
    p.add_argument(
        "--estimator",
        default=None,
        metavar="E[,E...]",
        help=f"estimators to sweep: {', '.join(ESTIMATORS.names())} (the same as --set "
        "estimator.kind=E1,E2; default: the scenario's)",
    )
    p.add_argument(
        "--selection",
        default=None,
        metavar="P[,P...]",
        help=f"the MPC's selection policies to sweep: {', '.join(SELECTIONS.names())} "
        "(the same as --set controller.selection=P1,P2)",
    )
    p.add_argument(
        "--search",
        default=None,
        metavar="on|off[,...]",
        help="sweep the search on a miss: on, off, or on,off (the same as --set controller.search=...)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=V1[,V2...]",
        dest="sets",
        help="sweep a scenario field, dotted as in the TOML file with list indices "
        "(robots.0.sigma=0.05,0.09; camera.sigma=0.07; sensor.fov_max.0=0.1); repeatable",
    )
    p.add_argument("--steps", type=int, default=None, help="steps K per run (default: the scenario's)")
    add_engine_argument(p)
    eng = p.add_mutually_exclusive_group()
    eng.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: the number of cores; at most 4 per core and what the memory "
        "holds at about 165 MB each)",
    )
    eng.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://HOST:8786 (needs vsmpc[dask])",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="local pool: a run taking longer becomes an error row and its worker is restarted "
        "(default: no limit; NLopt's COBYLA can hang inside one call)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="sweep folder (created, or resumed)")
    p.add_argument("--retry-errors", action="store_true", help="run again the runs recorded as errors")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.set_defaults(func=cmd_sweep)


def build_sweep(args: argparse.Namespace) -> Any:
    from vsmpc.errors import InputError
    from vsmpc.sweep import Sweep, parse_controllers, parse_horizons, parse_seeds, parse_set, parse_solvers

    s = load_any_scenario(args.scenario)
    if isinstance(s, FleetScenario):  # what means nothing for a fleet, in one line (vsmpc.fleet.sweep)
        from vsmpc.fleet.sweep import check_controllers, check_engine

        check_controllers([c.strip() for c in args.controller.split(",")])
        check_engine(args.engine)
    seeds = parse_seeds(args.seeds)
    horizons = parse_horizons(args.horizon) if args.horizon is not None else ()
    if args.solver is None:
        from vsmpc.backends import default_solver

        args.solver = default_solver(s.base if isinstance(s, FleetScenario) else s)
    solvers = parse_solvers(args.solver)
    texts = list(args.sets)
    search = None
    if args.search is not None:
        words = [w.strip() for w in args.search.split(",")]
        if not words or any(w not in ("on", "off") for w in words):
            raise InputError("--search", args.search, "expected on, off or on,off")
        search = ",".join("true" if w == "on" else "false" for w in words)
    for option, field, value in (
        ("--estimator", "estimator.kind", args.estimator),
        ("--selection", "controller.selection", args.selection),
        ("--search", "controller.search", search),
    ):
        if value is None:
            continue
        if any(text.partition("=")[0].strip() == field for text in texts):
            raise InputError(option, value, f"give it once: {option} or --set {field}, not both")
        texts.append(f"{field}={value}")
    controllers = parse_controllers(args.controller)
    baselines = [c for c in controllers if c != "mpc"]
    if baselines:  # the MPC's settings mean nothing to a baseline, as `vsmpc run` says
        for option, value in (("--selection", args.selection), ("--search", args.search)):
            if value is not None:
                raise InputError(option, value, f"applies to the MPC controller, not to --controller {baselines[0]}")
        for text in texts:
            field = text.partition("=")[0].strip()
            if field.startswith("controller."):
                raise InputError(
                    f"--set {field}",
                    text.partition("=")[2],
                    f"applies to the MPC controller, not to --controller {baselines[0]}",
                )
    sets = tuple(parse_set(text, s) for text in texts)
    return Sweep(
        scenario=s,
        seeds=seeds,
        horizons=horizons,
        solvers=solvers,
        sets=sets,
        steps=args.steps,
        controllers=controllers,
    )


_CHECKED_CELLS = 100
"""At most this many cells' scenarios are given the schedulability test before a sweep."""


def schedulability_warning(sweep: Any) -> str | None:
    """One line when the necessary condition of the schedulability test fails for some cell's scenario
    (the horizon, solver and controller do not enter it; the first :data:`_CHECKED_CELLS` cells), else None."""
    import itertools

    from vsmpc.schedulability import warning
    from vsmpc.sweep.spec import apply_set

    if isinstance(sweep.scenario, FleetScenario):  # the test is one camera's serving every robot
        return None
    names = [name for name, _ in sweep.sets]
    combos = list(itertools.islice(itertools.product(*(values for _, values in sweep.sets)), _CHECKED_CELLS))
    failing = []
    for combo in combos:
        s = sweep.scenario
        for name, value in zip(names, combo, strict=True):
            s = apply_set(s, name, value)
        line = warning(s, sweep.steps)
        if line is not None:
            failing.append((combo, line))
    if not failing:
        return None
    combo, line = failing[0]
    if not names:
        return line
    first = ", ".join(f"{name}={value}" for name, value in zip(names, combo, strict=True))
    return f"in {len(failing)} of {len(combos)} cells ({first} first): {line}"


def cmd_sweep(args: argparse.Namespace) -> int:
    from vsmpc.progress import progress as progress_bar
    from vsmpc.stats import format_table
    from vsmpc.sweep import SweepAborted, run_sweep
    from vsmpc.validation import check_workers

    check_workers(args.workers)  # 1 … 4 per core, and what the memory holds (about 165 MB each)
    sweep = build_sweep(args)
    if not args.quiet:
        line = schedulability_warning(sweep)
        if line is not None:
            print(f"warning: {line}", file=sys.stderr)
    bar: Any = None
    errors = 0

    def progress(done: int, total: int, row: dict[str, Any] | None) -> None:
        nonlocal bar, errors
        if bar is None:
            bar = progress_bar(total, "sweep", "run", enabled=not args.quiet, initial=done)
            if done and not args.quiet:
                print(f"resuming {args.out}: {done} of {total} runs already done", file=sys.stderr)
            return
        if row is not None and row["status"] == "error":
            errors += 1
            bar.set_postfix(errors=errors, refresh=False)
        bar.update(1)

    try:
        outcome = run_sweep(
            sweep,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress,
            retry_errors=args.retry_errors,
            timeout=args.timeout,
            engine=args.engine,
        )
    except SweepAborted as exc:
        print(
            f"vsmpc: sweep stopped: {exc}; finished runs are saved in {args.out}/results.jsonl, "
            "run the same command to resume",
            file=sys.stderr,
        )
        return 1
    finally:
        if bar is not None:
            bar.close()
    params = [name for name, _ in sweep.axes]
    n_err = sum(r["errors"] for r in outcome.table)
    fleet = isinstance(sweep.scenario, FleetScenario)
    if not args.quiet:
        if fleet:
            from vsmpc.fleet.sweep import format_fleet_table

            print(format_fleet_table(outcome.table, params))
        else:
            print(format_table(outcome.table, params, sweep.scenario.n_robots + 1))
        print(
            f"{outcome.ran} runs now, {outcome.skipped} already done; wrote {args.out}/summary.csv, "
            f"{args.out}/rates.png"
        )
    from vsmpc.results import solver_warning

    failing = [
        r for r in outcome.rows if r["status"] == "ok" and solver_warning(r.get("metrics", r), str(r.get("solver")))
    ]
    if failing:
        r = failing[0]
        print(
            f"WARNING: in {len(failing)} runs the chosen solver kept failing (rows' steps_solved_by); first: seed "
            f"{r['seed']} {r['cell']}: {solver_warning(r.get('metrics', r), str(r.get('solver')))}",
            file=sys.stderr,
        )
    if fleet:
        from vsmpc.fleet.sweep import failed_warning

        line = failed_warning(outcome.rows)
        if line is not None:
            print(f"WARNING: {line}", file=sys.stderr)
    if n_err:
        first = next(r for r in outcome.rows if r["status"] == "error")
        print(
            f"warning: {n_err} runs raised (recorded as error rows); first: seed {first['seed']} "
            f"{first['cell']}: {first['error']}",
            file=sys.stderr,
        )
    return 0

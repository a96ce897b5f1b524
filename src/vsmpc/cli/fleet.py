"""``vsmpc run`` and ``vsmpc horizon`` on a fleet scenario (``[[cameras]]``, ``[[landmarks]]``).

The same commands and options as one camera's (:mod:`vsmpc.cli.run`); ``--selection`` names the fleet
assignment (paper, lookahead, round-robin, greedy). Options that mean nothing for a fleet are one line and
exit 2: ``--controller`` other than mpc (the baselines are assignments), ``--noise`` (a noise file holds one
camera's draws), ``--estimator oracle``; ``--engine compiled`` where the compiled fleet loop does not run.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import FleetScenario


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'s' if n != 1 else ''}"


def _check_options(args: argparse.Namespace) -> None:
    from vsmpc.fleet.scenario import ASSIGNMENTS

    if getattr(args, "controller", "mpc") != "mpc":
        raise InputError(
            "--controller",
            args.controller,
            "a fleet flies the MPC on every camera; the baselines are assignments (--selection round-robin, greedy)",
        )
    if getattr(args, "noise", None) is not None:
        raise InputError("--noise", str(args.noise), "a noise file holds one camera's draws; a fleet draws its own")
    if getattr(args, "selection", None) is not None and args.selection not in ASSIGNMENTS:
        raise InputError("--selection", args.selection, f"a fleet's assignment is one of {', '.join(ASSIGNMENTS)}")
    if getattr(args, "estimator", None) not in (None, "paper", "kalman"):
        raise InputError("--estimator", args.estimator, "a fleet runs the paper or kalman estimator")
    if getattr(args, "solver", None) not in (None, "dp", "qp"):
        raise InputError("--solver", args.solver, "a fleet's cameras fly with dp or qp")


def configured(args: argparse.Namespace, f: FleetScenario) -> FleetScenario:
    """The fleet with the command line's estimator, selection and search."""

    _check_options(args)
    if getattr(args, "estimator", None) is not None:
        f = f.with_(estimator=dataclasses.replace(f.estimator, kind=args.estimator))
    sel, search = getattr(args, "selection", None), getattr(args, "search", None)
    if sel is not None or search is not None:
        c = f.controller
        f = f.with_(
            controller=dataclasses.replace(
                c, selection=sel or c.selection, search=c.search if search is None else search == "on"
            )
        )
    return f


def run_fleet(args: argparse.Namespace, f: FleetScenario) -> int:
    """``vsmpc run`` on a fleet: simulate, print the summary, write the run folder (figures, animation)."""
    from vsmpc import results
    from vsmpc.fleet.log import write_fleet_run
    from vsmpc.fleet.loop import FleetLoop
    from vsmpc.fleet.scenario import fleet_horizon
    from vsmpc.limits import folder_name
    from vsmpc.progress import progress

    f = configured(args, f)
    solver = args.solver or "dp"
    n = fleet_horizon(f)
    steps = f.steps if args.steps is None else args.steps
    if steps < 1:
        raise InputError("--steps", steps, "must be >= 1")
    a = f.controller.selection
    label = (
        f"{solver}-{a}"
        + ("-search" if f.controller.search else "")
        + ("" if f.estimator.kind == "paper" else f"-{f.estimator.kind}")
    )
    out = args.out or Path("runs") / f"{folder_name(f.name)}-N{n}-{label}-s{args.seed}"
    results.check_out_dir(Path(out), args.force)  # before the run: a place we may not write fails now
    loop = FleetLoop(f, horizon=n, solver=solver, seed=args.seed, steps=steps, engine=getattr(args, "engine", "auto"))
    if not args.quiet:
        for line in fleet_warnings(f, n):
            print(f"warning: {line}", file=sys.stderr)
    with progress(steps, f"{f.name} N={n} {label}", "step", enabled=not args.quiet) as bar:
        log = loop.run(progress=lambda _k: bar.update(1))
    if not args.quiet:
        print_fleet_summary(log)
        sys.stdout.flush()
    figures, animation = not args.no_figures, args.animate

    def also(folder: Path) -> None:
        if figures or animation:
            from vsmpc.fleet import plots

            if figures:
                plots.write_fleet_figures(log, folder)
            if animation:
                plots.animate_fleet(log, folder / "animation.gif", progress=not args.quiet)

    folder = write_fleet_run(log, out, force=args.force, also=also)
    if not args.quiet:
        names = ["run.npz", "summary.json", "figure.png", "top_view.png", "assignment.png", "animation.gif"]
        print(f"wrote {', '.join(f'{folder}/{n}' for n in names if (folder / n).exists())}")
    return 0


def fleet_warnings(f: FleetScenario, n: int) -> list[str]:
    """The horizon rule (28, corrected) per camera, and δ⁺ boxes too narrow for the area."""
    from vsmpc.horizon import report

    out = []
    for c in range(f.n_cameras):
        rep = report(f.view(c).with_(horizon=n))
        if not rep.corrected_check:
            out.append(
                f"camera {c + 1}: N = {n} > min Nmin_j = {min(rep.n_min):.2f}: the horizon rule (28, corrected) fails"
            )
        reach = min(f.sensors[c].fov_max) + f.tolerance.delta_plus
        if rep.span > reach:
            out.append(
                f"camera {c + 1}: targets are up to {rep.span:.2f} m apart on an axis, more than s_max + delta+ = "
                f"{reach:.2f} m: the delta+ boxes (21) conflict with the selected one; raise delta+"
            )
    return out


def print_fleet_summary(log: Any) -> None:
    from vsmpc.fleet.log import fleet_metrics

    m = fleet_metrics(log)
    f = log.fleet
    print(
        f"{f.name}: {_count(f.n_cameras, 'camera')}, {_count(f.n_landmarks, 'landmark')}, "
        f"{_count(f.n_robots, 'robot')}; N = {log.horizon}, "
        f"solver = {log.solver}, assignment = {log.assignment}, estimator = {log.estimator}, seed = {log.seed}, "
        f"{log.arrays['t'].size} steps in {log.wall_time:.3f} s"
    )
    print(
        f"success: {'yes' if m['success'] else 'no'}   strict (p_j <= p_max_j throughout): "
        f"{'yes' if m['strict'] else 'no'}   held (real errors within |delta-| throughout): "
        f"{'yes' if m['held'] else 'no'}"
    )
    print(
        f"{'camera':<12}{'path [m]':>10}{'landmark steps':>16}{'max p/p_max':>13}{'max err/|d-|':>14}"
        f"{'search steps':>14}"
    )
    for c in range(f.n_cameras):
        print(
            f"{f'camera {c + 1}':<12}{m['camera_distance'][c]:>10.2f}{m['landmark_sightings'][c]:>16}"
            f"{m['max_uncertainty_ratio_cameras'][c]:>13.3f}{m['held_ratio_cameras'][c]:>14.3f}{m['search_steps'][c]:>14}"
        )
    seen = m["steps_seen_by_camera"]
    print(
        f"{'robot':<12}{'err nominal [m]':>16}{'max p/p_max':>13}{'max err/|d-|':>14}"
        f"   steps seen by camera 1..{f.n_cameras}"
    )
    for i in range(f.n_robots):
        by = " ".join(str(seen[c][i]) for c in range(f.n_cameras))
        print(
            f"{f'robot {i + 1}':<12}{m['tracking_error_nominal'][i]:>16.4f}"
            f"{m['max_uncertainty_ratio_robots'][i]:>13.3f}{m['held_ratio_robots'][i]:>14.3f}   {by}"
        )
    ca = m["closest_approach"]
    if f.n_cameras > 1:
        a, b = ca["cameras"]
        print(
            f"closest approach between cameras: {ca['distance']:.3f} m (cameras {a + 1} and {b + 1} "
            f"at step {ca['step']}); "
            "cameras are assumed to fly at different altitudes (docs/interpretation.md §18)"
        )
    if m["failed_steps"]:
        print(f"WARNING: {m['failed_steps']} camera steps fell back (solver failed)", file=sys.stderr)


def horizon_fleet(args: argparse.Namespace, f: FleetScenario) -> int:
    """``vsmpc horizon`` on a fleet: (23)–(28) per camera, with the fleet's thresholds."""
    from vsmpc.fleet.estimation import fleet_thresholds
    from vsmpc.fleet.scenario import fleet_horizon
    from vsmpc.horizon import report

    n = fleet_horizon(f)
    p_cam, p_rob, n_min = fleet_thresholds(f, f.estimator.kind)
    print(
        f"fleet {f.name}: {_count(f.n_cameras, 'camera')}, {_count(f.n_landmarks, 'landmark')}, "
        f"{_count(f.n_robots, 'robot')}; tau = {f.tau} s, "
        f"delta- = {f.tolerance.delta_minus} m, estimator {f.estimator.kind}; horizon checked: N = {n}"
    )
    print(
        f"{'camera':<10}{'Nmin_0 (26)':>12}{'p_max_0':>12}{'d_max [m]':>11}{'N (27)':>8}{'(28) printed':>14}"
        f"{'(28) corrected':>16}"
    )
    for c in range(f.n_cameras):
        rep = report(f.view(c).with_(horizon=n))
        print(
            f"{f'camera {c + 1}':<10}{n_min[c, 0]:>12.2f}{p_cam[c]:>12.6g}{rep.d_max:>11.3f}{rep.n_auto:>8}"
            f"{'holds' if rep.printed_check else 'fails':>14}{'holds' if rep.corrected_check else 'FAILS':>16}"
        )
    print(f"{'robot':<10}{'Nmin_i (25)':>12}{'p_max_i':>12}   (over the noisiest camera, docs/interpretation.md §18)")
    for i in range(f.n_robots):
        print(f"{f'robot {i + 1}':<10}{n_min[0, i + 1]:>12.2f}{p_rob[i]:>12.6g}")
    return 0

"""Subcommands ``vsmpc run`` (simulate, summarise, write a run folder) and ``vsmpc horizon``."""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vsmpc.cli.common import (
    DefaultsFormatter,
    add_engine_argument,
    add_scenario_argument,
    choices_help,
    horizon_arg,
    load_any_scenario,
)
from vsmpc.errors import InputError
from vsmpc.horizon import report
from vsmpc.layout import Layout
from vsmpc.scenario import Scenario


def register(sub: argparse._SubParsersAction) -> None:
    from vsmpc.plugins import BACKENDS, CONTROLLERS, DEFAULT_SOLVER, ESTIMATORS, SELECTIONS

    run = sub.add_parser(
        "run",
        help="simulate the closed loop, print a summary, write a run folder",
        description="Simulate the closed loop of the paper and write OUT/run.npz and OUT/summary.json.",
        formatter_class=DefaultsFormatter,
    )
    add_scenario_argument(run)
    run.add_argument(
        "--horizon",
        type=horizon_arg,
        default=None,
        help="prediction horizon N, or 'auto' for eq. (27) (default: the scenario's)",
    )
    run.add_argument(
        "--solver",
        default=None,
        choices=BACKENDS.names(),
        help=choices_help(
            BACKENDS, f"the MPC backend (default: {DEFAULT_SOLVER}, or qp for the models {DEFAULT_SOLVER} cannot fly)"
        ),
    )
    run.add_argument(
        "--controller",
        default="mpc",
        choices=CONTROLLERS.names(),
        help=choices_help(CONTROLLERS, "camera controller") + " (default: mpc)",
    )
    run.add_argument(
        "--estimator",
        default=None,
        choices=ESTIMATORS.names(),
        help=choices_help(ESTIMATORS, "the estimator (default: the scenario's [estimator] kind)"),
    )
    run.add_argument(
        "--selection",
        default=None,
        choices=SELECTIONS.names(),
        help=choices_help(SELECTIONS, "the MPC's selection policy (default: the scenario's [controller] selection)"),
    )
    run.add_argument(
        "--search",
        default=None,
        choices=("on", "off"),
        help="search around the target's model after a miss (default: the scenario's, off)",
    )
    add_engine_argument(run)
    run.add_argument("--seed", type=int, default=0, help="seed of numpy.random.default_rng for all noise")
    run.add_argument("--steps", type=int, default=None, help="number of steps K (default: the scenario's)")
    run.add_argument(
        "--noise",
        type=Path,
        default=None,
        help="npz of standard normals camera (K,2), robots (K,Nr,2), measurements (K,Nr+1,2)",
    )
    run.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run folder (default: runs/<name>-N<N>-<solver>[-<estimator>][-<selection>][-search]-s<seed>, the "
        "name made safe for a folder, estimator, selection and search named when not the paper's)",
    )
    run.add_argument("--force", action="store_true", help="replace an existing --out folder")
    run.add_argument("--quiet", action="store_true", help="print nothing but errors")
    run.add_argument("--no-figures", action="store_true", help="do not draw OUT/figure.png and OUT/top_view.png")
    run.add_argument("--animate", action="store_true", help="also render OUT/animation.gif (see `vsmpc animate`)")
    run.set_defaults(func=cmd_run)

    hor = sub.add_parser(
        "horizon",
        help="print Nmin_j, p_max_j, d_max, N from (27), the check (28) and the schedulability test",
        description="Thresholds (23)-(26) and the estimator's, d_max (31)-(33), N from (27), both readings of "
        "(28), and the schedulability test: a necessary and a sufficient condition for a strict run "
        "(docs/interpretation.md §17).",
    )
    add_scenario_argument(hor)
    hor.add_argument("--horizon", type=horizon_arg, default=None, help="check this N instead of the scenario's")
    hor.set_defaults(func=cmd_horizon)


def cmd_horizon(args: argparse.Namespace) -> int:
    from vsmpc.horizon import box_half_width, view_states
    from vsmpc.schedulability import check

    s = load_any_scenario(args.scenario, args.horizon)
    if not isinstance(s, Scenario):
        from vsmpc.cli.fleet import horizon_fleet

        return horizon_fleet(args, s)
    rep = report(s)
    sched = check(s)
    names = Layout(s.n_robots).labels()
    print(f"scenario {s.name}: tau = {s.tau} s, delta- = {s.tolerance.delta_minus} m")
    own = any(abs(a - b) > 1e-12 * b for a, b in zip(sched.thresholds, rep.p_max, strict=True))
    extra = f"{f'p_max_j ({sched.estimator})':>20}" if own else ""
    print(f"{'target':<18}{'Nmin_j (25)-(26)':>18}{'p_max_j (23)':>16}{extra}")
    for name, nm, pm, th in zip(names, rep.n_min, rep.p_max, sched.thresholds, strict=True):
        print(f"{name:<18}{nm:>18.3f}{pm:>16.6g}" + (f"{th:>20.6g}" if own else ""))
    which = "its own, in the last column" if own else "those of (23)"
    print(f"estimator {sched.estimator}: strict compares its p_j with its thresholds, {which}")
    states = view_states(s)
    if rep.widening > 0 or len(states) > 1:
        over = ""
        for key in states[0]:
            ends = sorted({st[key] for st in states})
            over = f", the widest over {key} {ends[0]:g} ... {ends[-1]:g}"
        w = box_half_width(s)
        print(f"box (21) half-width w = {w:.4f} m{over}: each leg of d_max widened by sqrt2 w = {rep.widening:.4f} m")
    legs = f"d_m: {rep.leg_m.describe()}" + (f"; d_r: {rep.leg_r.describe()}" if rep.leg_r else "; d_r: one robot")
    print(f"d_max (31) = d_m (33) + d_r (32) = {rep.d_m:.4f} + {rep.d_r:.4f} = {rep.d_max:.4f} m  ({legs})")
    if rep.d_max_closed_form is not None:
        print(f"d_max by (31)-(33) in closed form (circles): {rep.d_max_closed_form:.4f} m")
    from vsmpc.models import CAMERA_MODELS

    print(CAMERA_MODELS.get(s.camera.model).describe_crossing(s.camera, s.tau, rep.d_max, rep.n_ratio, rep.n_auto))
    n_min = min(rep.n_min)
    print(f"horizon checked: N = {rep.horizon}")
    print(f"(28) as printed,  N >= min Nmin_j = {n_min:.3f}: {'holds' if rep.printed_check else 'fails'}")
    print(
        f"(28) corrected,   N <= min Nmin_j = {n_min:.3f}: {'holds' if rep.corrected_check else 'FAILS'}"
        "  (the reading we check, see docs/interpretation.md §6)"
    )
    for line in schedulability_lines(sched, names, s.steps):
        print(line)
    return 0


def schedulability_lines(r: Any, names: list[str], total: int) -> list[str]:
    """The schedulability section of ``vsmpc horizon`` (:func:`vsmpc.schedulability.check`) for a run of
    ``total`` steps (of which ``r.steps`` are analysed)."""
    n, k = len(names), r.steps
    least = [min(r.leg_min[i][j] for i in range(n) if i != j) for j in range(n)]
    run = f"a run of K = {k} steps" if k == total else f"the first K = {k} steps of a run of {total}"
    out = [
        f"schedulability (docs/interpretation.md §17), {run}, estimator {r.estimator}:",
        f"{'target':<18}{'g_j [m^2]':>12}{'p after sighting':>22}{'D_j upper':>11}{'D_j lower':>11}"
        f"{'least leg in':>14}{'longest leg in':>16}",
    ]
    for j, name in enumerate(names):
        after = f"{r.after_sighting[0][j]:.3g} .. {r.after_sighting[1][j]:.3g}"
        longest = max(r.leg_max[i][j] for i in range(n) if i != j)
        out.append(
            f"{name:<18}{r.growth[j]:>12.4g}{after:>22}{r.deadline[j]:>11.0f}{r.deadline_low[j]:>11.0f}"
            f"{least[j]:>14.1f}{longest:>16d}"
        )
    out.append("  D_j: the most steps between two sightings in a strict run, floor((p_max_j - p_after)/g_j) + 1")
    out.append("  legs [steps]: least from the speeds (16) and the widest view, longest from the camera model + settle")
    out.append(
        f"necessary (if it fails, no policy is strict): {'holds' if r.necessary_holds else 'FAILS'}"
        + ("" if r.long_run_holds or not r.necessary_holds else " in these K steps, not in a long run")
    )
    pairs = [(r.leg_min[i][j] + r.leg_min[j][i], i, j) for i in range(n) for j in range(i + 1, n)]
    trip, i, j = max(pairs, key=lambda p: p[0] / min(r.deadline[p[1]], r.deadline[p[2]]))
    bound = min(r.deadline[i], r.deadline[j])
    out.append(
        f"  (a) pairwise, L(i,j) + L(j,i) <= min(D_i, D_j): tightest {names[i]} <-> {names[j]}: "
        f"{r.leg_min[i][j]:.1f} + {r.leg_min[j][i]:.1f} = {trip:.1f} {'<=' if trip <= bound else '>'} {bound:.0f}"
    )
    out.append(
        f"  (b) utilisation, sum_j m_j/D_j = {r.utilisation:.3f} <= {r.utilisation_limit:.3f} in K steps "
        f"(1 in a long run): {'holds' if r.utilisation <= r.utilisation_limit else 'FAILS'}"
    )
    if r.violated:
        out.append(f"  violated: {r.violated}")
    held = dict(r.sensor_state)
    at = "".join(f", {key} held at {value:g}" for key, value in held.items())
    out.append(
        f"sufficient (if every sighting happens on arrival and the camera flies the legs' upper bounds{at}): "
        + ("holds" if r.sufficient_holds else "not shown schedulable (not a proof of infeasibility)")
    )
    if r.periodic:
        gaps = ", ".join(f"{g}/{d:.0f}" for g, d in zip(r.gaps, r.deadline_low, strict=True))
        out.append(
            f"  a cycle for ever: {' -> '.join(names[v] for v in r.cycle)}, period {r.period} steps, after "
            f"{r.lead_in} visits from the start (longest gap / D_j lower: {gaps})"
        )
    elif r.sufficient_holds:
        times = [[0] + [t for v, t in r.schedule if v == j] + [k] for j in range(n)]  # K - last <= D too
        gaps = ", ".join(
            f"{max(b - a for a, b in itertools.pairwise(m))}/{d:.0f}"
            for m, d in zip(times, r.deadline_low, strict=True)
        )
        shown = " -> ".join(names[v] for v, _ in r.schedule[: n + 2])
        out.append(
            f"  a schedule of the K steps with the legs of each departure (no cycle with the legs' bounds over "
            f"the run): {len(r.schedule)} visits, {shown} -> ... (longest gap / D_j lower: {gaps})"
        )
    else:
        out.append(f"  {r.reason}")
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from vsmpc import results
    from vsmpc.horizon import resolve
    from vsmpc.simulation import load_noise
    from vsmpc.validation import check_runnable

    s = load_any_scenario(args.scenario, args.horizon)
    if not isinstance(s, Scenario):  # a fleet: vsmpc.cli.fleet
        from vsmpc.cli.fleet import run_fleet

        return run_fleet(args, s)
    if args.estimator is not None:
        s = s.with_(estimator=dataclasses.replace(s.estimator, kind=args.estimator))
    if args.selection is not None or args.search is not None:
        if args.controller != "mpc":
            raise InputError(
                "--selection" if args.selection is not None else "--search",
                args.selection or args.search,
                f"applies to the MPC controller, not to --controller {args.controller}",
            )
        s = s.with_(
            controller=dataclasses.replace(
                s.controller,
                selection=args.selection or s.controller.selection,
                search=s.controller.search if args.search is None else args.search == "on",
            )
        )
    if args.solver is None:
        from vsmpc.backends import default_solver

        args.solver = default_solver(s)
    n = resolve(s)
    steps = s.steps if args.steps is None else args.steps
    if steps < 1:
        raise InputError("--steps", steps, "must be >= 1")
    label = args.solver if args.controller == "mpc" else args.controller
    from vsmpc.limits import folder_name
    from vsmpc.run_view import run_label

    out = args.out or Path("runs") / f"{folder_name(s.name)}-N{n}-{run_label(s, label)}-s{args.seed}"  # in runs/
    check_runnable(s, n, steps, args.solver if args.controller == "mpc" else "baseline")
    noise = load_noise(args.noise, steps, s.n_robots) if args.noise else None
    staging = results.Staging(out, args.force)
    try:  # open inside the try: a SIGTERM right after the temporary folder is made must remove it too
        staging.open()  # the folder's place is checked writable before the simulation, not after it
        return _run(args, s, n, steps, noise, label, staging)
    finally:
        staging.discard()


def _run(args: argparse.Namespace, s: Any, n: int, steps: int, noise: Any, label: str, staging: Any) -> int:
    from vsmpc import results
    from vsmpc.simulation import simulate

    for path in staging.stale:
        print(f"removed {path}: the temporary folder of a run that was killed", file=sys.stderr)
    if not args.quiet:
        for line in scenario_warnings(s, n, steps):
            print(f"warning: {line}", file=sys.stderr)

    from vsmpc.progress import progress

    with progress(steps, f"{s.name} N={n} {label}", "step", enabled=not args.quiet) as bar:
        log = simulate(
            s,
            horizon=n,
            solver=args.solver,
            seed=args.seed,
            steps=steps,
            noise=noise,
            controller=args.controller,
            progress=lambda _k: bar.update(1),
            engine=args.engine,
        )
    if args.noise:
        log.meta["noise_file"] = str(args.noise)
    figures = figure_writer(log, not args.no_figures, args.animate, args.quiet)
    if not args.quiet:  # the summary first: the figures take longer than the run
        print_summary(log, results.metrics(log))
        sys.stdout.flush()
    folder = results.write_run(log, staging.out, also=figures, staging=staging)
    if not args.quiet:
        drawn = [n for n in ("figure.png", "top_view.png", "vehicles.png", "animation.gif") if (folder / n).exists()]
        print(f"wrote {', '.join(f'{folder}/{n}' for n in ['run.npz', 'summary.json', *drawn])}")
    return 0


def scenario_warnings(s: Any, n: int, steps: int | None = None) -> list[str]:
    """What a user should know before a run of ``steps`` (the scenario's by default): the horizon rule
    (27)-(28), conflicting δ⁺ boxes, and the schedulability test's necessary condition."""
    from vsmpc.schedulability import warning

    rep = report(s)
    out = []
    n_min = min(rep.n_min)
    if rep.n_auto > n_min:
        out.append(
            f"the horizon rule fails for this scenario: (27) needs N >= {rep.n_auto}, but the drift exceeds "
            f"|delta-| after min Nmin_j = {n_min:.2f} steps (28, corrected); "
            "no horizon guarantees the corrections"
        )
    elif n > n_min:
        out.append(
            f"N = {n} > min Nmin_j = {n_min:.2f}: the horizon rule (28, corrected) fails; "
            "drift may exceed |delta-| before the camera arrives"
        )
    reach = min(s.sensor.fov_max) + s.tolerance.delta_plus
    if rep.span > reach:
        out.append(
            f"targets are up to {rep.span:.2f} m apart on an axis, more than s_max + delta+ = {reach:.2f} m: "
            "the delta+ boxes (21) of the other targets conflict with the selected one; raise delta+"
        )
    line = warning(s, steps)
    if line is not None:
        out.append(line)
    return out


def figure_writer(log: Any, figures: bool, animation: bool, quiet: bool) -> Callable[[Path], None] | None:
    """The ``also`` of :func:`vsmpc.results.write_run`: figures and animation into the temporary folder."""
    if not (figures or animation):
        return None

    def write(folder: Path) -> None:
        from vsmpc.plotting import RunView, write_figures

        run = RunView.from_log(log)
        if figures:
            from vsmpc.vehicle_plots import write_vehicle_figure

            write_figures(run, folder)
            write_vehicle_figure(run, folder)
        if animation:
            from vsmpc.animation import animate

            animate(run, folder / "animation.gif", progress=not quiet)

    return write


def print_summary(log: Any, m: dict[str, Any]) -> None:
    from vsmpc.results import solver_warning

    s = log.scenario
    who = f"solver = {log.solver}" if log.controller == "mpc" else f"controller = {log.controller}"
    print(
        f"{s.name}: N = {log.horizon}, {who}, seed = {log.seed}, {log.arrays['t'].size} steps in {log.wall_time:.3f} s"
    )
    startup = log.meta.get("startup_time", 0.0)
    if isinstance(startup, float) and startup >= 0.5:  # a compile (or a slow load) before the first step
        print(f"start-up: {startup:.1f} s loading or compiling the solver's code before the first step (not counted)")

    print(
        f"success: {'yes' if m['success'] else 'no'}   strict (p_j <= p_max_j throughout): "
        f"{'yes' if m['strict'] else 'no'}   held (real errors within |delta-| throughout): "
        f"{'yes' if m['held'] else 'no'}"
    )
    print(
        f"{'target':<18}{'err nominal [m]':>16}{'err desired [m]':>16}{'steps seen':>12}{'visits':>8}"
        f"{'max p/p_max':>13}{'max err/|d-|':>14}"
    )
    names = Layout(s.n_robots).labels()
    for j, name in enumerate(names):
        en = f"{m['tracking_error_nominal'][j - 1]:.4f}" if j else "-"
        ed = f"{m['tracking_error_desired'][j - 1]:.4f}" if j else "-"
        print(
            f"{name:<18}{en:>16}{ed:>16}{m['steps_seen'][j]:>12}{m['visits'][j]:>8}"
            f"{m['max_uncertainty_ratio'][j]:>13.3f}{m['held_ratio'][j]:>14.3f}"
        )
    counts = m["status_counts"]
    faults = ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
    print(
        f"solve time: median {m['solve_time_median'] * 1e6:.0f} us, p99 {m['solve_time_p99'] * 1e6:.0f} us, "
        f"max {m['solve_time_max'] * 1e6:.0f} us; status flags: {faults}"
    )
    if counts.get("VIOLATION"):
        print(
            f"  (VIOLATION {counts['VIOLATION']}: steps whose plan cannot reach the selected target's box (21) "
            "within the horizon, so the exact penalty returns the least violation: normal in transit, not an error)"
        )
    by = m.get("steps_solved_by", {})
    if any(n for name, n in by.items() if name != log.solver):
        print("steps solved by: " + ", ".join(f"{name} {n}" for name, n in by.items()))
    warning = solver_warning(m, log.solver)
    if warning is not None:
        print(f"WARNING: {warning}", file=sys.stderr)
    if m.get("search_phases"):
        print(f"search on a miss: {m['search_phases']} phases, {m['search_steps']} steps")

"""Subcommands ``vsmpc plot``, ``vsmpc animate`` and ``vsmpc compare`` on existing run folders.

Their outputs follow the rule of :mod:`vsmpc.outputs`: a file vsmpc did not write is never
replaced; ``--force`` replaces a file vsmpc wrote; the default outputs in RUN_DIR (``plot``'s
figures, ``animate``'s ``animation.gif``) are drawn again without it.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vsmpc.cli.common import DefaultsFormatter, add_force_argument
from vsmpc.errors import InputError
from vsmpc.outputs import check_output, write_output


def register(sub: argparse._SubParsersAction) -> None:
    plot = sub.add_parser(
        "plot",
        help="draw figure.png (the paper's Fig. 4/5) and top_view.png of a run folder",
        description="Draw RUN_DIR/figure.png (one panel per robot, the landmark, the uncertainties, as the "
        "paper's Fig. 4/5) and RUN_DIR/top_view.png (as the paper's Fig. 1).",
    )
    plot.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder written by `vsmpc run`")
    plot.add_argument("--out-dir", type=Path, default=None, help="write the PNGs here instead of RUN_DIR")
    add_force_argument(plot, "figures in --out-dir")
    plot.set_defaults(func=cmd_plot)

    anim = sub.add_parser(
        "animate",
        help="render the run's top view over time as a GIF (or MP4 with ffmpeg)",
        description="Animate the top view of a run: camera and field of view, robots real and model, desired "
        "points, landmark, the selected target, p_j/p_max_j bars. GIF by Pillow; .mp4 needs ffmpeg "
        "(pip install imageio-ffmpeg, or ffmpeg on PATH).",
        formatter_class=DefaultsFormatter,
    )
    anim.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder written by `vsmpc run`")
    anim.add_argument("--out", type=Path, default=None, help="output .gif or .mp4 (default: RUN_DIR/animation.gif)")
    anim.add_argument("--stride", type=int, default=1, help="draw every S-th step")
    anim.add_argument("--fps", type=float, default=None, help="frames per second (default: real time, 1/(tau S))")
    anim.add_argument("--dpi", type=int, default=80, help="frame resolution (80: 640 x 360 pixels)")
    anim.add_argument("--quiet", action="store_true", help="no progress bar")
    add_force_argument(anim, "--out file")
    anim.set_defaults(func=cmd_animate)

    cmp = sub.add_parser(
        "compare",
        help="draw two runs' uncertainties and tracking errors side by side",
        description="Draw p_j/p_max_j and |r_i - r_i,nominal| of RUN_A and RUN_B side by side "
        "(e.g. N = 1 against N = 22 on the same seed).",
    )
    cmp.add_argument("run_a", type=Path, metavar="RUN_A")
    cmp.add_argument("run_b", type=Path, metavar="RUN_B")
    cmp.add_argument(
        "--out", type=Path, default=None, help="output PNG (default: compare-<A>-vs-<B>.png next to RUN_A)"
    )
    add_force_argument(cmp, "--out file")
    cmp.set_defaults(func=cmd_compare)


def _fleet(folder: Path) -> Any:
    """The fleet run in ``folder`` (:func:`vsmpc.fleet.log.read_fleet_run`), or None for a one-camera run."""
    from vsmpc.fleet.log import is_fleet_folder, read_fleet_run

    return read_fleet_run(folder) if is_fleet_folder(folder) else None


def cmd_plot(args: argparse.Namespace) -> int:
    from vsmpc import plotting
    from vsmpc.vehicle_plots import has_vehicle_states, vehicles_figure

    fleet = _fleet(args.run_dir)
    out_dir = args.out_dir or args.run_dir
    option = "--out-dir" if args.out_dir is not None else "RUN_DIR"
    if not out_dir.is_dir():
        raise InputError(option, str(out_dir), "not a folder")
    if fleet is not None:  # a fleet's figures: every camera (vsmpc.fleet.plots)
        from vsmpc.fleet import plots

        figures = [
            ("figure.png", lambda: plots.uncertainty_panels(fleet)[0].figure),
            ("top_view.png", lambda: plots.top_view(fleet)[0].figure),
            ("assignment.png", lambda: plots.assignment_figure(fleet)[0].figure),
        ]
    else:
        run = plotting.RunView.from_folder(args.run_dir)
        figures = [
            ("figure.png", lambda: plotting.paper_figure(run)),
            ("top_view.png", lambda: plotting.top_view_figure(run)),
        ]
        if has_vehicle_states(run):  # the states of the models beyond the paper
            figures.append(("vehicles.png", lambda: vehicles_figure(run)))
    own = args.out_dir is None  # RUN_DIR's own figures are drawn again without --force
    for name, _ in figures:  # every file checked before any is written
        check_output(out_dir / name, option, force=args.force, own=own)

    def drawer(make: Callable[[], Any]) -> Callable[[Path], object]:
        return lambda tmp: plotting.save(make(), tmp)

    paths = [write_output(out_dir / name, drawer(make), option, force=args.force, own=own) for name, make in figures]
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from vsmpc.animation import FORMATS, animate, ffmpeg_path
    from vsmpc.plotting import RunView

    out = args.out or args.run_dir / "animation.gif"
    if out.suffix.lower() not in FORMATS:
        raise InputError("--out", str(out), "must end in .gif or .mp4")
    if out.suffix.lower() == ".mp4" and ffmpeg_path() is None:
        raise InputError("--out", str(out), "MP4 needs ffmpeg: pip install imageio-ffmpeg, or write a .gif")
    if not 1 <= args.stride <= 10**6:
        raise InputError("--stride", args.stride, "must be between 1 and 1000000")
    if args.fps is not None and not (0.1 <= args.fps <= 240):
        raise InputError("--fps", args.fps, "must be between 0.1 and 240")
    if not 10 <= args.dpi <= 600:
        raise InputError("--dpi", args.dpi, "must be between 10 and 600")
    fleet = _fleet(args.run_dir)
    if fleet is not None:
        return _animate_fleet(args, fleet, out)
    run = RunView.from_folder(args.run_dir)
    if args.stride > run.steps:
        raise InputError("--stride", args.stride, f"must be <= the run's {run.steps} steps")
    option, own = ("--out", False) if args.out is not None else ("RUN_DIR", True)
    check_output(out, option, force=args.force, own=own)  # before the frames are drawn
    if not out.parent.is_dir():
        raise InputError(option, str(out), "its folder does not exist")
    frames = [0]

    def write(tmp: Path) -> None:
        frames[0] = animate(run, tmp, stride=args.stride, fps=args.fps, dpi=args.dpi, progress=not args.quiet)

    write_output(out, write, option, force=args.force, own=own)
    print(f"wrote {out} ({frames[0]} frames)", file=sys.stdout)
    return 0


def _animate_fleet(args: argparse.Namespace, fleet: Any, out: Path) -> int:
    """``vsmpc animate`` of a fleet run: a GIF of every camera (:func:`vsmpc.fleet.plots.animate_fleet`)."""
    from vsmpc.fleet.plots import animate_fleet

    if out.suffix.lower() != ".gif":
        raise InputError("--out", str(out), "a fleet run is animated as a .gif")
    steps = int(fleet.arrays["t"].size)
    if args.stride > steps:
        raise InputError("--stride", args.stride, f"must be <= the run's {steps} steps")
    option, own = ("--out", False) if args.out is not None else ("RUN_DIR", True)
    check_output(out, option, force=args.force, own=own)
    if not out.parent.is_dir():
        raise InputError(option, str(out), "its folder does not exist")
    stride = None if args.stride == 1 else args.stride
    fps = 25 if args.fps is None else args.fps
    write_output(out, lambda tmp: animate_fleet(fleet, tmp, fps=fps, stride=stride), option, force=args.force, own=own)
    print(f"wrote {out}", file=sys.stdout)
    return 0


def _compare_fleets(runs: list[Any]) -> Any:
    """Two fleet runs' top views side by side (one figure)."""
    from matplotlib.figure import Figure

    from vsmpc.fleet.plots import top_view

    fig = Figure(figsize=(14, 6.5), layout="constrained")
    for ax, log in zip(fig.subplots(1, 2), runs, strict=True):
        top_view(log, ax=ax)
        ax.set_title(f"{log.fleet.name}: {log.assignment}, seed {log.seed}")
    return fig


def cmd_compare(args: argparse.Namespace) -> int:
    from vsmpc import plotting

    fleets = [_fleet(args.run_a), _fleet(args.run_b)]
    if (fleets[0] is None) != (fleets[1] is None):
        plotting.RunView.from_folder(args.run_a if fleets[0] is None else args.run_b)  # not a run at all: its error
        raise InputError("RUN_B", str(args.run_b), "compare two fleet runs or two one-camera runs, not one of each")
    runs: list[Any]
    if fleets[0] is not None:
        runs = fleets
    else:
        runs = [plotting.RunView.from_folder(args.run_a), plotting.RunView.from_folder(args.run_b)]
    a, b = args.run_a.resolve(), args.run_b.resolve()
    out = args.out or a.parent / f"compare-{a.name}-vs-{b.name}.png"  # next to the runs
    if args.out is None:  # named from the working folder when under it (a message shortens a long path)
        with contextlib.suppress(ValueError, OSError):
            out = out.relative_to(Path.cwd().resolve())
    check_output(out, "--out", force=args.force)
    if not out.parent.is_dir():
        raise InputError("--out", str(out), "folder does not exist")
    draw = _compare_fleets if fleets[0] is not None else plotting.compare_figure
    write_output(out, lambda p: plotting.save(draw(runs), p), "--out", force=args.force)
    print(f"wrote {out}")
    return 0

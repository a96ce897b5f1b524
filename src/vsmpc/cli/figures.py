"""Subcommands ``vsmpc plot``, ``vsmpc animate`` and ``vsmpc compare`` on existing run folders."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from vsmpc.atomic import write_with
from vsmpc.cli.common import DefaultsFormatter
from vsmpc.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    plot = sub.add_parser(
        "plot",
        help="draw figure.png (the paper's Fig. 4/5) and top_view.png of a run folder",
        description="Draw RUN_DIR/figure.png (one panel per robot, the landmark, the uncertainties, as the "
        "paper's Fig. 4/5) and RUN_DIR/top_view.png (as the paper's Fig. 1).",
    )
    plot.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder written by `vsmpc run`")
    plot.add_argument("--out-dir", type=Path, default=None, help="write the PNGs here instead of RUN_DIR")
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
    cmp.set_defaults(func=cmd_compare)


def _write_atomic(path: Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file next to ``path``, then rename it into place."""
    if path.parent and not path.parent.is_dir():
        raise InputError("--out", str(path), "folder does not exist")
    return write_with(path, write)


def cmd_plot(args: argparse.Namespace) -> int:
    from vsmpc import plotting

    run = plotting.RunView.from_folder(args.run_dir)
    out_dir = args.out_dir or args.run_dir
    if not out_dir.is_dir():
        raise InputError("--out-dir", str(out_dir), "not a folder")
    paths = [
        _write_atomic(out_dir / "figure.png", lambda p: plotting.save(plotting.paper_figure(run), p)),
        _write_atomic(out_dir / "top_view.png", lambda p: plotting.save(plotting.top_view_figure(run), p)),
    ]
    from vsmpc.vehicle_plots import has_vehicle_states, vehicles_figure

    if has_vehicle_states(run):  # the states of the models beyond the paper
        paths.append(_write_atomic(out_dir / "vehicles.png", lambda p: plotting.save(vehicles_figure(run), p)))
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
    run = RunView.from_folder(args.run_dir)
    if args.stride > run.steps:
        raise InputError("--stride", args.stride, f"must be <= the run's {run.steps} steps")
    frames = [0]

    def write(tmp: Path) -> None:
        frames[0] = animate(run, tmp, stride=args.stride, fps=args.fps, dpi=args.dpi, progress=not args.quiet)

    _write_atomic(out, write)
    print(f"wrote {out} ({frames[0]} frames)", file=sys.stdout)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from vsmpc import plotting

    runs = [plotting.RunView.from_folder(args.run_a), plotting.RunView.from_folder(args.run_b)]
    a, b = args.run_a.resolve(), args.run_b.resolve()
    out = args.out or a.parent / f"compare-{a.name}-vs-{b.name}.png"  # next to the runs
    _write_atomic(out, lambda p: plotting.save(plotting.compare_figure(runs), p))
    print(f"wrote {out}")
    return 0

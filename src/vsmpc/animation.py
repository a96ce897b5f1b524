"""Animation of a run's top view: camera and field of view, robots real and model, desired points,
landmark, the selected target (20) highlighted, a bar chart of p_j / p_max_j (23), the time.

Frames are steps 0, S, 2S, … < K for a stride S (``ceil(K / S)`` frames). GIF is written with
Pillow (always available with matplotlib), one adaptive palette per frame. MP4 (H.264) needs an
ffmpeg binary: the one of the optional package ``imageio-ffmpeg`` (``pip install imageio-ffmpeg``)
or ``ffmpeg`` on PATH; :func:`ffmpeg_path` finds it at run time. The default frame rate is real
time, fps = 1 / (τ S). Positions in metres, times in seconds.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from vsmpc.errors import InputError
from vsmpc.plotting import (
    CAMERA_COLOR,
    DESIRED_COLOR,
    FOV_COLOR,
    RunView,
    fov_square,
    robot_color,
    target_color,
    target_name,
)

FRAME_SIZE = (8.0, 4.5)
"""Frame size [inches]; at the default 80 dpi, 640 × 360 pixels (even, as H.264 needs)."""
FORMATS = (".gif", ".mp4")


def ffmpeg_path() -> str | None:
    """An ffmpeg binary: imageio-ffmpeg's if that package is installed, else ``ffmpeg`` on PATH, else None."""
    try:
        import imageio_ffmpeg  # type: ignore[import-not-found,unused-ignore]

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except Exception:
        return shutil.which("ffmpeg")


def frame_steps(steps: int, stride: int) -> range:
    """The steps drawn: 0, stride, 2·stride, … < steps."""
    return range(0, steps, stride)


class TopViewAnimator:
    """A figure of the top view whose artists :meth:`draw` moves to step k."""

    def __init__(self, run: RunView, dpi: int = 80) -> None:
        self.run = run
        a = run.arrays
        self.fig = Figure(figsize=FRAME_SIZE, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(
            1, 2, width_ratios=(3.2, 1.0), left=0.07, right=0.98, bottom=0.11, top=0.9, wspace=0.25
        )
        ax = self.fig.add_subplot(grid[0, 0])
        bars = self.fig.add_subplot(grid[0, 1])
        self.ax, self.bars_ax = ax, bars
        nr = run.n_robots

        # static: desired paths, landmark, fixed limits covering the whole run
        for i in range(nr):
            ax.plot(*a["robots_desired"][:, i].T, color=DESIRED_COLOR, lw=2.0, alpha=0.35)
        ax.plot(*a["landmark"], "*", color="black", markersize=12, zorder=5)
        pts = np.concatenate(
            [
                a["camera"],
                a["camera_model"],
                a["robots"].reshape(-1, 2),
                a["robots_model"].reshape(-1, 2),
                a["robots_desired"].reshape(-1, 2),
                a["landmark"][None, :],
            ]
        )
        pad = max(float(np.max(np.abs(run.fov_max))), float(np.max(np.abs(run.fov_min)))) + 0.03
        lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.25)

        # moving: trails, current positions, field of view, selection ring, time
        (self.cam_trail,) = ax.plot([], [], color=CAMERA_COLOR, lw=0.8, alpha=0.5)
        self.robot_trails = [ax.plot([], [], color=robot_color(i), lw=1.0)[0] for i in range(nr)]
        (self.cam,) = ax.plot([], [], "s", color=CAMERA_COLOR, markersize=6, label="camera $c$")
        (self.cam_model,) = ax.plot([], [], "s", mfc="none", color=CAMERA_COLOR, markersize=8, label="model $c_m$")
        self.robots = [
            ax.plot([], [], "o", color=robot_color(i), markersize=6, label=f"robot {i + 1}")[0] for i in range(nr)
        ]
        self.models = [ax.plot([], [], "o", mfc="none", color=robot_color(i), markersize=9)[0] for i in range(nr)]
        (self.desired,) = ax.plot([], [], "x", color=DESIRED_COLOR, markersize=7, mew=2, label="desired $r_i^*$")
        (self.ring,) = ax.plot([], [], "o", mfc="none", markersize=18, mew=2.0, color="black")
        self.fov = fov_square(run, a["camera"][0], edgecolor=FOV_COLOR, lw=1.6)
        ax.add_patch(self.fov)
        self.time = ax.set_title(" ", fontsize=10, loc="left")
        ax.legend(loc="upper right", fontsize=6, ncols=2, framealpha=0.6)

        # bar chart of p_j / p_max_j
        self.ratio = a["uncertainty"] / a["threshold"][None, :]
        names = [target_name(j) for j in range(nr + 1)]
        self.bars = bars.bar(
            range(nr + 1),
            self.ratio[0],
            color=[target_color(j) for j in range(nr + 1)],
            edgecolor="none",
            linewidth=2.0,
        )
        bars.axhline(1.0, color="gray", ls="--", lw=1.0)
        bars.set_xticks(range(nr + 1), names, rotation=45, fontsize=7)
        bars.set_ylim(0, max(1.5, 1.05 * float(self.ratio.max())))
        bars.set_title("$p_j / p_{max_j}$", fontsize=9)
        self.fig.suptitle(run.title, fontsize=9)
        self.moving = [
            self.cam_trail,
            *self.robot_trails,
            self.cam,
            self.cam_model,
            *self.robots,
            *self.models,
            self.desired,
            self.ring,
            self.fov,
            self.time,
            *self.bars,
        ]
        for artist in self.moving:
            artist.set_animated(True)
        self._background: Any = None

    def draw(self, k: int) -> None:
        """Move every artist to step k and render the canvas (static background drawn once, then blitted)."""
        a, run = self.run.arrays, self.run
        self.cam_trail.set_data(*a["camera"][: k + 1].T)
        for i, line in enumerate(self.robot_trails):
            line.set_data(*a["robots"][: k + 1, i].T)
            self.robots[i].set_data([a["robots"][k, i, 0]], [a["robots"][k, i, 1]])
            self.models[i].set_data([a["robots_model"][k, i, 0]], [a["robots_model"][k, i, 1]])
        self.cam.set_data([a["camera"][k, 0]], [a["camera"][k, 1]])
        self.cam_model.set_data([a["camera_model"][k, 0]], [a["camera_model"][k, 1]])
        self.desired.set_data(*a["robots_desired"][k].T)
        fmin, fmax = run.fov_at(k)  # the view grows and shrinks with a chosen altitude
        self.fov.set_xy(tuple(a["camera"][k] + fmin))
        self.fov.set_width(float(fmax[0] - fmin[0]))
        self.fov.set_height(float(fmax[1] - fmin[1]))
        j = int(a["selected"][k])
        target = a["landmark"] if j == 0 else a["robots_model"][k, j - 1]
        self.ring.set_data([target[0]], [target[1]])
        self.ring.set_color(target_color(j))
        seen = [target_name(int(i)) for i in np.flatnonzero(a["seen"][k])]
        self.time.set_text(
            f"t = {a['t'][k]:5.2f} s   selected: {target_name(j)}   seen: {', '.join(seen) if seen else '-'}"
        )
        for n, bar in enumerate(self.bars):
            bar.set_height(float(self.ratio[k, n]))
            bar.set_edgecolor("red" if n == j else "none")
        if self._background is None:
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._background)
        for artist in self.moving:
            self.fig.draw_artist(artist)

    def frame(self) -> Image.Image:
        """The current canvas as an RGB image."""
        return Image.fromarray(np.asarray(self.canvas.buffer_rgba())[..., :3])


def animate(
    run: RunView,
    out: str | Path,
    *,
    stride: int = 1,
    fps: float | None = None,
    dpi: int = 80,
    progress: bool = True,
    on_frame: Callable[[int], None] | None = None,
) -> int:
    """Render the run's top view every ``stride`` steps into ``out`` (``.gif`` or ``.mp4``); returns the frame
    count ``ceil(K / stride)``. ``fps`` defaults to real time, 1 / (τ · stride)."""
    out = Path(out)
    if stride < 1:
        raise InputError("--stride", stride, "must be >= 1")
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise InputError("--out", str(out), "must end in .gif or .mp4")
    t = run.arrays["t"]
    tau = float(t[1] - t[0]) if t.size > 1 else 0.04
    rate = 1.0 / (tau * stride) if fps is None else float(fps)
    if not (math.isfinite(rate) and rate > 0):
        raise InputError("--fps", fps, "must be > 0")
    exe = ffmpeg_path() if suffix == ".mp4" else None
    if suffix == ".mp4" and exe is None:
        raise InputError("--out", str(out), "MP4 needs ffmpeg: pip install imageio-ffmpeg, or write a .gif")
    steps = frame_steps(run.steps, stride)
    anim = TopViewAnimator(run, dpi=dpi)

    from vsmpc.progress import progress as progress_bar

    with progress_bar(len(steps), f"animate {out.name}", "frame", enabled=progress) as bar:

        def render(k: int) -> None:
            anim.draw(k)
            bar.update(1)
            if on_frame is not None:
                on_frame(k)

        if suffix == ".gif":
            frames = []
            for k in steps:
                render(k)
                frames.append(anim.frame().quantize(colors=128, method=Image.Quantize.FASTOCTREE))
            frames[0].save(
                out, save_all=True, append_images=frames[1:], duration=round(1000.0 / rate), loop=0, disposal=1
            )
        else:
            w, h = anim.canvas.get_width_height()
            cmd = [
                str(exe),
                "-y",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                f"{w}x{h}",
                "-r",
                f"{rate:g}",
                "-i",
                "-",
                "-c:v",
                "libx264",
                "-pix_fmt",
                "yuv420p",
                str(out),
            ]
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
            assert proc.stdin is not None
            try:
                for k in steps:
                    render(k)
                    proc.stdin.write(np.ascontiguousarray(np.asarray(anim.canvas.buffer_rgba())[..., :3]).tobytes())
            finally:
                _, err = proc.communicate()
            if proc.returncode != 0:
                raise InputError("--out", str(out), f"ffmpeg failed: {err.decode(errors='replace').strip()[:200]}")
    return len(steps)

"""No file vsmpc did not write is ever replaced (issue 27, Hardening III), by any command that writes.

For each of ``run``, ``sweep``, ``plot``, ``animate``, ``compare``, ``scenarios --copy`` and
``consistency``: a user's file at the output path (a text file, a PNG or GIF drawn without vsmpc)
is refused with and without ``--force`` (exit 2, one line naming the option and the path, the file
and its folder unchanged, no temporary file left); a file vsmpc wrote is replaced with ``--force``
(or without it for the command's own default outputs); a folder, a symbolic link or a FIFO at the
output path is refused without hanging. Then the messages and the valid inputs the issue lists.

Every path given to a command is relative to the test's folder (``monkeypatch.chdir``), so that the
one-line message, which shortens long values, shows it whole.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from vsmpc.cli import main
from vsmpc.limits import folder_name
from vsmpc.marks import mark
from vsmpc.outputs import written_by_vsmpc
from vsmpc.scenario_file import PACKAGED

DATA = Path(__file__).parent / "data"
PAPER = PACKAGED / "paper.toml"
NOTES = b"my notes: three years of work\n"
SWEEP = ["sweep", "--seeds", "0:1", "--steps", "5", "--workers", "1", "--quiet"]
RUN = ["run", "--steps", "5", "--no-figures", "--quiet"]
FORCE = [[], ["--force"]]
FORCE_IDS = ["plain", "force"]


# ---------------------------------------------------------------------------- helpers
class Hang(BaseException):
    """Raised by the deadline: not an OSError (TimeoutError is one, and the CLI reports those)."""


@contextmanager
def deadline(seconds: float = 20.0) -> Iterator[None]:
    """Fail (not hang) if the block takes longer than ``seconds``: a FIFO opened for reading or writing waits."""

    def expired(signum: int, frame: Any) -> None:
        raise Hang(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _one_line(err: str) -> None:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def _snapshot(folder: Path) -> dict[str, object]:
    """Every entry under ``folder`` (links not followed): a file's bytes and inode, a link's target, a kind."""
    out: dict[str, object] = {}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        if p.is_symlink():
            out[str(p.relative_to(folder))] = ("link", os.readlink(p))
        elif p.is_dir():
            out[str(p.relative_to(folder))] = "folder"
        elif p.is_file():
            out[str(p.relative_to(folder))] = (p.read_bytes(), st.st_ino, st.st_mtime_ns)
        else:
            out[str(p.relative_to(folder))] = ("special", st.st_mode)
    return out


def _refused(argv: list[str], target: str | Path, option: str, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``argv`` in the current folder: exit 2, one line naming ``option`` and ``target``, nothing changed."""
    here = Path.cwd()
    before = _snapshot(here)
    with deadline():
        rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    _one_line(err)
    assert err.startswith(f"vsmpc: error: {option}: "), err
    assert f"'{target}'" in err, err  # the path as given, whole
    assert _snapshot(here) == before  # the file, its folder, no temporary file left
    return err


def user_text(path: Path) -> None:
    path.write_bytes(NOTES)


def user_png(path: Path) -> None:
    """A PNG drawn with matplotlib directly (its own Software chunk, not vsmpc's)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5), dpi=50)
    fig.add_subplot().plot([0, 1], [1, 0])
    fig.savefig(path, format="png")


def user_gif(path: Path) -> None:
    """An animated GIF made with Pillow, with a comment of its own."""
    from PIL import Image

    frames = [Image.new("RGB", (16, 16), c) for c in ("red", "blue")]
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], loop=0, comment=b"holiday")


def user_mp4(path: Path) -> None:
    """The start of an MP4 (an ftyp box) that vsmpc did not write."""
    path.write_bytes(b"\x00\x00\x00\x18ftypisom\x00\x00\x02\x00isomiso2" + b"\x00\x00\x00\x08free")


USERS: dict[str, Callable[[Path], None]] = {"notes": user_text, "png": user_png, "gif": user_gif}


def make_special(path: Path, kind: str) -> None:
    if kind == "folder":
        path.mkdir()
        (path / "inside.txt").write_bytes(NOTES)
    elif kind == "symlink":  # to a user's file elsewhere: writing through it would replace that file
        other = path.parent / "elsewhere"
        other.mkdir(exist_ok=True)
        (other / "target.txt").write_bytes(NOTES)
        path.symlink_to(other / "target.txt")
    elif kind == "dangling":  # writing through it would create a file where it points
        path.symlink_to(path.parent / "nowhere" / "made.txt")
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        raise AssertionError(kind)


SPECIALS = ["folder", "symlink", "dangling", "fifo"]


def _tiny(*args: Any, **kwargs: Any) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1), dpi=20)
    fig.add_subplot().plot([0, 1])
    return fig


def _tiny_figures(mp: pytest.MonkeyPatch) -> None:
    import vsmpc.plotting

    for name in ("paper_figure", "top_view_figure", "compare_figure"):
        mp.setattr(vsmpc.plotting, name, _tiny)


@pytest.fixture
def cheap_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """The figures of plot and compare drawn tiny (the rule of outputs is under test, not the drawing)."""
    _tiny_figures(monkeypatch)


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Outputs vsmpc wrote: ``run`` (a run folder with its figures and animation), ``bare`` (a run folder
    without figures), ``figures/`` (plot --out-dir), ``anim.gif``, ``paper.toml``
    (scenarios --copy) and ``sweep`` (a sweep folder with consistency.csv and nees.png)."""
    root = tmp_path_factory.mktemp("made")
    old = Path.cwd()
    os.chdir(root)
    try:
        assert main([*RUN, "--out", "bare"]) == 0
        shutil.copytree("bare", "run")
        with pytest.MonkeyPatch.context() as mp:  # figures drawn tiny: the rule is under test, not the drawing
            _tiny_figures(mp)
            assert main(["plot", "run"]) == 0
        assert main(["animate", "run", "--quiet"]) == 0
        Path("figures").mkdir()  # what plot --out-dir writes (the mark is in the files, not the folder)
        for name in ("figure.png", "top_view.png"):
            shutil.copy(Path("run", name), Path("figures", name))
        shutil.copy(Path("run", "animation.gif"), "anim.gif")
        assert main(["scenarios", "--copy", "paper", "paper.toml"]) == 0
        assert main([*SWEEP, "--out", "sweep"]) == 0
        assert main(["consistency", "sweep", "--quiet"]) == 0
    finally:
        os.chdir(old)
    return root


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_outputs_of_vsmpc_carry_its_mark_and_users_files_do_not(made, here):
    for name in ("run/figure.png", "run/top_view.png", "run/animation.gif", "figures/figure.png"):
        assert written_by_vsmpc(made / name), name
    for name in ("anim.gif", "paper.toml", "sweep/summary.csv", "sweep/rates.png"):
        assert written_by_vsmpc(made / name), name
    for name in ("sweep/consistency.csv", "sweep/nees.png"):
        assert written_by_vsmpc(made / name), name
    for name, make in [*USERS.items(), ("mp4", user_mp4)]:
        make(here / f"user.{name}")
        assert not written_by_vsmpc(here / f"user.{name}"), name
    shutil.copy(made / "figures" / "figure.png", "copy.png")  # the mark travels with the file, not its folder
    assert written_by_vsmpc("copy.png")
    for name in ("png", "gif", "mp4"):  # the mark makes any of them vsmpc's (what write_output does)
        mark(here / f"user.{name}")
        assert written_by_vsmpc(here / f"user.{name}"), name
    edited = PAPER.read_bytes().replace(b"steps = 375", b"steps = 370")
    Path("edited.toml").write_bytes(edited)
    assert edited != PAPER.read_bytes() and not written_by_vsmpc("edited.toml")


# ---------------------------------------------------------------------------- run
@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize(("kind", "name"), [("notes", "notes.txt"), ("png", "picture.png")])
def test_run_out_that_is_a_users_file_is_refused_and_called_a_file(kind, name, force, here, capsys):
    USERS[kind](here / name)
    err = _refused([*RUN, "--out", name, *force], name, "--out", capsys)
    assert "is a file" in err and "folder exists" not in err


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", ["symlink", "dangling", "fifo"])
def test_run_out_that_is_a_link_or_a_fifo_is_refused(kind, force, here, capsys):
    make_special(here / "out", kind)
    err = _refused([*RUN, "--out", "out", *force], "out", "--out", capsys)
    assert "folder exists" not in err
    assert not (here / "nowhere").exists()


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("folder", ["plain", "run-folder"])
def test_run_never_touches_a_folder_holding_a_users_file(folder, force, made, here, capsys):
    out = here / "out"
    if folder == "run-folder":  # a run folder the user put a file into is theirs now
        shutil.copytree(made / "run", out)
    else:
        out.mkdir()
    user_text(out / "notes.txt")
    user_png(out / "figure.png" if folder == "plain" else out / "sketch.txt")
    err = _refused([*RUN, "--out", "out", *force], "out", "--out", capsys)
    assert ("not a vsmpc run folder" if force else "folder exists (use --force") in err


def test_run_replaces_a_run_folder_it_wrote_with_force_only(made, here, capsys):
    shutil.copytree(made / "bare", "out")
    err = _refused([*RUN, "--out", "out"], "out", "--out", capsys)
    assert "use --force" in err
    old = (here / "out" / "run.npz").stat().st_ino
    assert main([*RUN, "--seed", "1", "--out", "out", "--force"]) == 0
    assert '"seed": 1' in (here / "out" / "summary.json").read_text()
    assert (here / "out" / "run.npz").stat().st_ino != old
    assert sorted(p.name for p in here.iterdir()) == ["out"]  # no temporary folder left


# ---------------------------------------------------------------------------- sweep
@pytest.mark.parametrize(("kind", "name"), [("notes", "notes.txt"), ("png", "picture.png")])
def test_sweep_out_that_is_a_users_file_is_refused_and_called_a_file(kind, name, here, capsys):
    USERS[kind](here / name)
    err = _refused([*SWEEP, "--out", name], name, "--out", capsys)
    assert "is a file" in err and "folder exists" not in err


@pytest.mark.parametrize("kind", ["symlink", "dangling", "fifo"])
def test_sweep_out_that_is_a_link_or_a_fifo_is_refused(kind, here, capsys):
    make_special(here / "out", kind)
    err = _refused([*SWEEP, "--out", "out"], "out", "--out", capsys)
    assert "not a folder, not a folder" not in err
    if kind == "fifo":
        assert "FIFO" in err


def test_sweep_refuses_a_fifo_in_place_of_its_lock_file(here, capsys):
    (here / "out").mkdir()
    os.mkfifo(here / "out" / ".lock")
    err = _refused([*SWEEP, "--out", "out"], "out/.lock", "--out", capsys)
    assert "FIFO" in err


def test_sweep_never_touches_a_folder_holding_a_users_file(here, capsys):
    (here / "out").mkdir()
    user_text(here / "out" / "notes.txt")
    user_png(here / "out" / "rates.png")
    err = _refused([*SWEEP, "--out", "out"], "out", "--out", capsys)
    assert "not a sweep folder" in err


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("summary.csv", "notes"),
        ("rates.png", "png"),
        ("consistency.csv", "notes"),
        ("nees.png", "png"),
        ("rates.png", "folder"),
        ("summary.csv", "symlink"),
        ("rates.png", "fifo"),
    ],
)
def test_sweep_never_replaces_a_users_file_among_its_products(name, kind, made, here, capsys):
    shutil.copytree(made / "sweep", "out")
    (here / "out" / name).unlink()
    if kind in USERS:
        USERS[kind](here / "out" / name)
    else:
        make_special(here / "out" / name, kind)
    _refused([*SWEEP, "--out", "out"], f"out/{name}", "--out", capsys)


def test_sweep_rewrites_the_products_it_wrote(made, here, capsys):
    shutil.copytree(made / "sweep", "out")
    old = {n: (here / "out" / n).stat().st_ino for n in ("summary.csv", "rates.png")}
    assert main([*SWEEP, "--out", "out"]) == 0, capsys.readouterr().err
    for n, ino in old.items():
        assert (here / "out" / n).stat().st_ino != ino and written_by_vsmpc(here / "out" / n), n
    assert not [p for p in (here / "out").iterdir() if p.name.startswith(".") and p.name != ".lock"]


# ---------------------------------------------------------------------------- plot
@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", ["notes", "png"])
def test_plot_never_replaces_a_users_figure(kind, force, made, here, capsys):
    shutil.copytree(made / "bare", "run")
    (here / "figs").mkdir()
    USERS[kind](here / "figs" / "top_view.png")
    err = _refused(["plot", "run", "--out-dir", "figs", *force], "figs/top_view.png", "--out-dir", capsys)
    assert "not written by vsmpc" in err
    assert not (here / "figs" / "figure.png").exists()  # every file is checked before any is written


@pytest.mark.parametrize("kind", ["notes", "png"])
def test_plot_never_replaces_a_users_file_in_run_dir(kind, made, here, capsys):
    """RUN_DIR's figures are redrawn without --force only when vsmpc wrote them."""
    shutil.copytree(made / "bare", "run")
    user_text(here / "run" / "notes.txt")  # a folder the user added to: its PNGs are judged by their mark
    USERS[kind](here / "run" / "figure.png")
    assert "not written by vsmpc" in _refused(["plot", "run"], "run/figure.png", "RUN_DIR", capsys)


def test_plot_never_replaces_a_text_file_named_like_a_figure_in_a_run_folder(made, here, capsys):
    shutil.copytree(made / "run", "run")
    user_text(here / "run" / "figure.png")
    for force in FORCE:
        assert "not written by vsmpc" in _refused(["plot", "run", *force], "run/figure.png", "RUN_DIR", capsys)


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", SPECIALS)
def test_plot_refuses_a_folder_a_link_or_a_fifo_for_a_figure(kind, force, made, here, capsys):
    shutil.copytree(made / "bare", "run")
    (here / "figs").mkdir()
    make_special(here / "figs" / "figure.png", kind)
    _refused(["plot", "run", "--out-dir", "figs", *force], "figs/figure.png", "--out-dir", capsys)
    assert not (here / "nowhere").exists()


@pytest.mark.parametrize("kind", ["notes", "symlink", "fifo"])
def test_plot_out_dir_that_is_not_a_folder_is_refused(kind, made, here, capsys):
    shutil.copytree(made / "bare", "run")
    if kind == "notes":
        user_text(here / "figs")
    else:
        make_special(here / "figs", kind)
    _refused(["plot", "run", "--out-dir", "figs", "--force"], "figs", "--out-dir", capsys)


def test_plot_replaces_figures_it_wrote(made, here, cheap_figures, capsys):
    shutil.copytree(made / "bare", "run")
    shutil.copytree(made / "figures", "figs")
    err = _refused(["plot", "run", "--out-dir", "figs"], "figs/figure.png", "--out-dir", capsys)
    assert "use --force" in err
    old = (here / "figs" / "figure.png").stat().st_ino
    assert main(["plot", "run", "--out-dir", "figs", "--force"]) == 0
    assert (here / "figs" / "figure.png").stat().st_ino != old and written_by_vsmpc(here / "figs" / "figure.png")
    assert sorted(p.name for p in (here / "figs").iterdir()) == ["figure.png", "top_view.png"]
    # RUN_DIR's own figures are drawn again without --force
    shutil.copytree(made / "run", "own")
    old = (here / "own" / "top_view.png").stat().st_ino
    assert main(["plot", "own"]) == 0
    assert (here / "own" / "top_view.png").stat().st_ino != old


# ---------------------------------------------------------------------------- animate
@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize(("kind", "name"), [("notes", "notes.gif"), ("gif", "holiday.gif"), ("mp4", "clip.mp4")])
def test_animate_never_replaces_a_users_file(kind, name, force, made, here, capsys):
    shutil.copytree(made / "bare", "run")
    {"mp4": user_mp4, **USERS}[kind](here / name)
    err = _refused(["animate", "run", "--out", name, "--quiet", *force], name, "--out", capsys)
    assert "not written by vsmpc" in err or "MP4 needs ffmpeg" in err


def test_animate_never_replaces_a_users_gif_in_run_dir(made, here, capsys):
    shutil.copytree(made / "bare", "run")
    user_text(here / "run" / "notes.txt")
    user_gif(here / "run" / "animation.gif")
    for force in FORCE:
        err = _refused(["animate", "run", "--quiet", *force], "run/animation.gif", "RUN_DIR", capsys)
        assert "not written by vsmpc" in err


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", SPECIALS)
def test_animate_refuses_a_folder_a_link_or_a_fifo(kind, force, made, here, capsys):
    shutil.copytree(made / "bare", "run")
    make_special(here / "a.gif", kind)
    _refused(["animate", "run", "--out", "a.gif", "--quiet", *force], "a.gif", "--out", capsys)
    assert not (here / "nowhere").exists()


def test_animate_replaces_an_animation_it_wrote(made, here, capsys):
    shutil.copytree(made / "run", "run")
    shutil.copy(made / "anim.gif", "a.gif")
    err = _refused(["animate", "run", "--out", "a.gif", "--quiet"], "a.gif", "--out", capsys)
    assert "use --force" in err
    old = (here / "a.gif").stat().st_ino
    assert main(["animate", "run", "--out", "a.gif", "--quiet", "--force", "--stride", "2"]) == 0
    assert (here / "a.gif").stat().st_ino != old and written_by_vsmpc(here / "a.gif")
    old = (here / "run" / "animation.gif").stat().st_ino  # RUN_DIR's own, without --force
    assert main(["animate", "run", "--quiet", "--stride", "5"]) == 0
    assert (here / "run" / "animation.gif").stat().st_ino != old
    assert sorted(p.name for p in here.iterdir()) == ["a.gif", "run"]


# ---------------------------------------------------------------------------- compare
@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize(("kind", "name"), [("notes", "notes.txt"), ("png", "picture.png"), ("png", None)])
def test_compare_never_replaces_a_users_file(kind, name, force, made, here, capsys):
    shutil.copytree(made / "bare", "a")
    shutil.copytree(made / "run", "b")
    target = name or "compare-a-vs-b.png"  # the default, next to RUN_A
    USERS[kind](here / target)
    out = ["--out", name] if name else []
    err = _refused(["compare", "a", "b", *out, *force], target, "--out", capsys)
    assert "not written by vsmpc" in err


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", SPECIALS)
def test_compare_refuses_a_folder_a_link_or_a_fifo(kind, force, made, here, capsys):
    shutil.copytree(made / "bare", "a")
    make_special(here / "c.png", kind)
    _refused(["compare", "a", "a", "--out", "c.png", *force], "c.png", "--out", capsys)
    assert not (here / "nowhere").exists()


def test_compare_replaces_a_figure_it_wrote_with_force_only(made, here, cheap_figures, capsys):
    shutil.copytree(made / "bare", "a")
    assert main(["compare", "a", "a", "--out", "c.png"]) == 0
    assert written_by_vsmpc(here / "c.png")
    err = _refused(["compare", "a", "a", "--out", "c.png"], "c.png", "--out", capsys)
    assert "use --force" in err
    old = (here / "c.png").stat().st_ino
    assert main(["compare", "a", "a", "--out", "c.png", "--force"]) == 0
    assert (here / "c.png").stat().st_ino != old and written_by_vsmpc(here / "c.png")
    assert sorted(p.name for p in here.iterdir()) == ["a", "c.png"]


# ---------------------------------------------------------------------------- scenarios --copy
@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize(("kind", "name"), [("notes", "notes.txt"), ("notes", "mine.toml"), ("png", "picture.png")])
def test_scenarios_copy_never_replaces_a_users_file(kind, name, force, here, capsys):
    USERS[kind](here / name)
    err = _refused(["scenarios", "--copy", "paper", name, *force], name, "--copy", capsys)
    assert "not written by vsmpc" in err


def test_scenarios_copy_never_replaces_an_edited_copy(made, here, capsys):
    Path("mine.toml").write_bytes(PAPER.read_bytes().replace(b"steps = 375", b"steps = 370"))
    err = _refused(["scenarios", "--copy", "paper", "mine.toml", "--force"], "mine.toml", "--copy", capsys)
    assert "not written by vsmpc" in err


@pytest.mark.parametrize("force", FORCE, ids=FORCE_IDS)
@pytest.mark.parametrize("kind", SPECIALS)
def test_scenarios_copy_refuses_a_folder_a_link_or_a_fifo(kind, force, made, here, capsys):
    if kind == "folder":  # DEST a folder: the copy goes into it, as paper.toml, which is a folder here
        make_special(here / "paper.toml", kind)
        dest, target = ".", "paper.toml"
    else:
        make_special(here / "copy.toml", kind)
        dest = target = "copy.toml"
        if kind == "symlink":  # a link to an unedited copy is still refused
            (here / "elsewhere" / "target.txt").write_bytes(PAPER.read_bytes())
    _refused(["scenarios", "--copy", "paper", dest, *force], target, "--copy", capsys)
    assert not (here / "nowhere").exists()


def test_scenarios_copy_replaces_an_unedited_copy_with_force_only(made, here, capsys):
    shutil.copy(made / "paper.toml", "copy.toml")
    err = _refused(["scenarios", "--copy", "paper", "copy.toml"], "copy.toml", "--copy", capsys)
    assert "use --force" in err
    old = (here / "copy.toml").stat().st_ino
    assert main(["scenarios", "--copy", "patrol", "copy.toml", "--force"]) == 0
    assert (here / "copy.toml").stat().st_ino != old
    assert (here / "copy.toml").read_bytes() == (PACKAGED / "patrol.toml").read_bytes()
    assert sorted(p.name for p in here.iterdir()) == ["copy.toml"]


# ---------------------------------------------------------------------------- consistency
@pytest.mark.parametrize(("name", "kind"), [("consistency.csv", "notes"), ("nees.png", "png"), ("nees.png", "notes")])
def test_consistency_never_replaces_a_users_file(name, kind, made, here, capsys):
    shutil.copytree(made / "sweep", "s")
    (here / "s" / "consistency.csv").unlink()
    (here / "s" / "nees.png").unlink()
    USERS[kind](here / "s" / name)
    err = _refused(["consistency", "s", "--quiet"], f"s/{name}", "SWEEP_DIR", capsys)
    assert "not written by vsmpc" in err


@pytest.mark.parametrize("name", ["consistency.csv", "nees.png"])
@pytest.mark.parametrize("kind", SPECIALS)
def test_consistency_refuses_a_folder_a_link_or_a_fifo(kind, name, made, here, capsys):
    shutil.copytree(made / "sweep", "s")
    (here / "s" / name).unlink()
    make_special(here / "s" / name, kind)
    _refused(["consistency", "s", "--quiet"], f"s/{name}", "SWEEP_DIR", capsys)
    assert not (here / "s" / "nowhere").exists()


def test_consistency_rewrites_the_files_it_wrote(made, here, capsys):
    shutil.copytree(made / "sweep", "s")
    old = {n: (here / "s" / n).stat().st_ino for n in ("consistency.csv", "nees.png")}
    assert main(["consistency", "s", "--quiet"]) == 0, capsys.readouterr().err
    for n, ino in old.items():
        assert (here / "s" / n).stat().st_ino != ino and written_by_vsmpc(here / "s" / n), n
    assert sorted(p.name for p in (here / "s").iterdir()) == sorted(p.name for p in (made / "sweep").iterdir())


# ---------------------------------------------------------------------------- a full disk
def _full(*args: Any, **kwargs: Any) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")  # no file name: deep inside a writer


@pytest.mark.parametrize("command", ["run", "plot", "animate", "compare", "scenarios", "consistency"])
def test_a_full_disk_names_the_file_the_user_asked_for(command, made, here, monkeypatch, cheap_figures, capsys):
    import vsmpc.animation
    import vsmpc.atomic
    import vsmpc.plotting
    import vsmpc.results

    shutil.copytree(made / "bare", "run")
    shutil.copytree(made / "sweep", "s")
    argv, target, patch = {
        "run": ([*RUN, "--out", "out"], "out", (vsmpc.results, "write_into")),
        "plot": (["plot", "run", "--out-dir", "."], "figure.png", (vsmpc.plotting, "save")),
        "animate": (["animate", "run", "--out", "a.gif", "--quiet"], "a.gif", (vsmpc.animation, "animate")),
        "compare": (["compare", "run", "run", "--out", "c.png"], "c.png", (vsmpc.plotting, "save")),
        "scenarios": (["scenarios", "--copy", "paper", "p.toml"], "p.toml", (vsmpc.atomic, "mark")),
        "consistency": (["consistency", "s", "--quiet"], "s/consistency.csv", (vsmpc.atomic, "mark")),
    }[command]
    monkeypatch.setattr(*patch, _full)
    before = sorted(p.name for p in here.rglob("*"))
    assert main(argv) == 1
    err = capsys.readouterr().err
    _one_line(err)
    assert f"{target}: No space left on device" in err, err
    assert sorted(p.name for p in here.rglob("*")) == before  # no temporary file, no half output


CHILD = """
import resource, sys
import vsmpc
vsmpc.simulate(vsmpc.paper_scenario(), steps=2)  # the kernels compiled and cached before the limit
resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))  # paper.toml is 2 KB, run.npz 6 KB
from vsmpc.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize(
    ("argv", "target"),
    [(["scenarios", "--copy", "paper", "p.toml"], "p.toml"), ([*RUN, "--out", "out"], "out")],
    ids=["scenarios", "run"],
)
def test_a_file_size_limit_names_the_file_the_user_asked_for(argv, target, here):
    """A real write failing (RLIMIT_FSIZE: EFBIG, as Python ignores SIGXFSZ) in a child process."""
    proc = subprocess.run([sys.executable, "-c", CHILD, *argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    _one_line(proc.stderr)
    assert f"cannot write or read {target}: File too large" in proc.stderr, proc.stderr
    assert list(here.iterdir()) == []  # nothing left, not even a temporary file


# ---------------------------------------------------------------------------- valid inputs that run
def _scenario(text: str) -> str:
    return PAPER.read_text(encoding="utf-8").replace('name = "paper"', text, 1)


def test_a_scenario_starting_with_a_byte_order_mark_runs(here, capsys):
    Path("bom.toml").write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    assert main(["run", "bom.toml", "--steps", "5", "--no-figures", "--quiet", "--out", "out"]) == 0, (
        capsys.readouterr().err
    )
    assert (here / "out" / "run.npz").is_file()


def test_a_scenario_named_with_spaces_and_other_scripts_runs_into_a_safe_folder(here, capsys):
    name = "Szenario ü 日本"
    Path("s.toml").write_text(_scenario(f'name = "{name}"'), encoding="utf-8")
    assert main(["run", "s.toml", "--steps", "5", "--no-figures", "--quiet"]) == 0, capsys.readouterr().err
    assert folder_name(name) == "Szenario-u"
    assert [p.name for p in (here / "runs").iterdir()] == ["Szenario-u-N22-dp-s0"]
    assert sorted(p.name for p in here.iterdir()) == ["runs", "s.toml"]
    summary = json.loads((here / "runs" / "Szenario-u-N22-dp-s0" / "summary.json").read_text(encoding="utf-8"))
    assert summary["scenario"]["name"] == name


def test_a_stopping_waypoint_path_with_times_before_t0_runs(here, capsys):
    text = PAPER.read_text(encoding="utf-8")
    start, end = text.index("[robots.trajectory]"), text.index("[[robots]]", text.index("[robots.trajectory]"))
    path = '[robots.trajectory]\nkind = "waypoints"\npoints = [[0.4, 0.7], [0.5, 0.7]]\ntimes = [-2.0, 0.5]\n\n'
    Path("w.toml").write_text(text[:start] + path + text[end:], encoding="utf-8")
    assert main(["run", "w.toml", "--steps", "5", "--no-figures", "--quiet", "--out", "out"]) == 0, (
        capsys.readouterr().err
    )
    assert (here / "out" / "run.npz").is_file()


@pytest.mark.parametrize("path", sorted((DATA / "names").glob("*.toml")), ids=lambda p: p.stem)
def test_formerly_refused_names_run_into_a_folder_under_runs(path, here, capsys):
    shutil.copy(path, "s.toml")
    assert main(["run", "s.toml", "--steps", "3", "--no-figures", "--quiet"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in here.iterdir()) == ["runs", "s.toml"]  # nothing outside runs/
    (folder,) = (here / "runs").iterdir()
    assert folder.is_dir() and not folder.is_symlink() and (folder / "run.npz").is_file()
    assert folder.resolve().parent == (here / "runs").resolve()


def test_a_scenario_file_vsmpc_saved_is_recognised_by_its_first_line(tmp_path: Path) -> None:
    from vsmpc.marks import toml_is_marked, toml_mark
    from vsmpc.scenario import paper_scenario

    saved = paper_scenario().save(tmp_path / "saved.toml")
    assert saved.read_text().splitlines()[0] == toml_mark() and toml_mark().startswith("# written by vsmpc ")
    assert written_by_vsmpc(saved)
    older = tmp_path / "older.toml"
    older.write_text("# written by vsmpc 0.1.0\r\nname = 'x'\n")  # another version, CRLF: still vsmpc's
    assert written_by_vsmpc(older)
    for text in ("name = 'x'\n# written by vsmpc 0.2.0\n", "# written by vsmpcx\n", " # written by vsmpc 1\n"):
        other = tmp_path / "other.toml"
        other.write_text(text)  # the mark on another line, or another word: the user's
        assert not written_by_vsmpc(other), text
    assert not toml_is_marked(b"") and toml_is_marked(b"# written by vsmpc")
    (tmp_path / "saved.csv").write_bytes(saved.read_bytes())  # the mark counts for TOML files only
    assert not written_by_vsmpc(tmp_path / "saved.csv")
    assert main(["scenarios", "--copy", "paper", str(saved), "--force"]) == 0  # vsmpc's: --force replaces

"""``vsmpc scenarios``: list the packaged scenarios, or copy one out to edit it."""

from __future__ import annotations

import argparse
import difflib
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    p = sub.add_parser(
        "scenarios",
        help="list the packaged scenarios, or copy one out (--copy NAME DEST) to edit it",
        description="List the scenarios that come with vsmpc (any command takes their name in place of a "
        "file), or copy one out to a new file to edit it. An existing DEST is replaced only with --force and "
        "only if vsmpc wrote it (an unedited copy of a packaged scenario, or a file Scenario.save wrote: its first "
        "line is '# written by vsmpc ...'); any other is never touched.",
    )
    p.add_argument(
        "--copy",
        nargs=2,
        metavar=("NAME", "DEST"),
        default=None,
        help="write the packaged scenario NAME to the new file DEST",
    )
    from vsmpc.cli.common import add_force_argument

    add_force_argument(p, "DEST that vsmpc wrote (an unedited copy of a packaged scenario, or a saved scenario)")
    p.set_defaults(func=cmd_scenarios)


def _summary(path: Path, width: int) -> str:
    """The scenario's opening comment (its first lines starting with ``#``, joined), shortened to ``width``
    characters at a word boundary (``…`` marks the cut)."""
    import textwrap

    from vsmpc.reading import SCENARIO_BYTES, read_text

    words = []
    for line in read_text(path, "scenario", SCENARIO_BYTES).splitlines():
        if not line.startswith("#"):
            break
        words.append(line.lstrip("#").strip())
    return textwrap.shorten(" ".join(words), width=max(width, 20), placeholder=" …")


def cmd_scenarios(args: argparse.Namespace) -> int:
    from vsmpc.errors import InputError
    from vsmpc.fleet.file import load
    from vsmpc.outputs import check_output, write_output
    from vsmpc.reading import SCENARIO_BYTES, read_bytes
    from vsmpc.scenario_file import PACKAGED, fleet_names, packaged_names

    names = packaged_names() + fleet_names()
    files = {n: PACKAGED / f"{n}.toml" for n in packaged_names()} | {
        n: PACKAGED / "fleets" / f"{n}.toml" for n in fleet_names()
    }
    if args.copy is None:
        import shutil

        width = max(len(n) for n in names)
        columns = shutil.get_terminal_size((120, 24)).columns  # a pipe: 120, or $COLUMNS
        for name in names:
            s = load(name)
            cams = getattr(s, "n_cameras", 1)
            who = f"{cams} cameras," if cams > 1 else ""
            head = f"{name:<{width}}  {who:<11}{s.n_robots:>3} robots, {s.steps} steps, N = {s.horizon}  "
            print(head + _summary(files[name], columns - len(head)))
        return 0
    name, dest_text = args.copy
    if name not in names:
        close = difflib.get_close_matches(name.replace("_", "-"), names, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"packaged scenarios: {', '.join(names)}"
        raise InputError("--copy", name, f"no packaged scenario of that name; {hint}")
    dest = Path(dest_text)
    if dest.is_dir():
        dest = dest / f"{name}.toml"
    check_output(dest, "--copy", force=args.force)  # an existing DEST: only an unedited copy, with --force
    if not dest.parent.is_dir():
        raise InputError("--copy", str(dest), "its folder does not exist")
    data = read_bytes(files[name], "--copy", SCENARIO_BYTES)
    write_output(dest, lambda tmp: tmp.write_bytes(data), "--copy", force=args.force)
    print(f"wrote {dest}: edit it, then vsmpc run {dest}")
    return 0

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
        "only if it is an unedited copy of a packaged scenario (a file vsmpc wrote); any other is never touched.",
    )
    p.add_argument(
        "--copy",
        nargs=2,
        metavar=("NAME", "DEST"),
        default=None,
        help="write the packaged scenario NAME to the new file DEST",
    )
    from vsmpc.cli.common import add_force_argument

    add_force_argument(p, "DEST that is an unedited copy of a packaged scenario")
    p.set_defaults(func=cmd_scenarios)


def _summary(path: Path) -> str:
    """The scenario's first comment line, without the ``#``."""
    from vsmpc.reading import SCENARIO_BYTES, read_text

    for line in read_text(path, "scenario", SCENARIO_BYTES).splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def cmd_scenarios(args: argparse.Namespace) -> int:
    from vsmpc.errors import InputError
    from vsmpc.outputs import check_output, write_output
    from vsmpc.reading import SCENARIO_BYTES, read_bytes
    from vsmpc.scenario_file import PACKAGED, load, packaged_names

    names = packaged_names()
    if args.copy is None:
        width = max(len(n) for n in names)
        for name in names:
            s = load(name)
            print(
                f"{name:<{width}}  {s.n_robots:>3} robots, {s.steps} steps, N = {s.horizon}  "
                f"{_summary(PACKAGED / f'{name}.toml')}"
            )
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
    data = read_bytes(PACKAGED / f"{name}.toml", "--copy", SCENARIO_BYTES)
    write_output(dest, lambda tmp: tmp.write_bytes(data), "--copy", force=args.force)
    print(f"wrote {dest}: edit it, then vsmpc run {dest}")
    return 0

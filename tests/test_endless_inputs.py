"""Hardening III: endless inputs and deep nesting, at every place a command reads a file it is given.

Each place vsmpc reads a user-given file (a scenario, ``--noise``, a run folder's ``run.npz`` and
``summary.json`` for ``plot``, ``animate``, ``compare`` and :func:`vsmpc.playback.replay`, a sweep
folder's ``sweep.json`` and ``results.jsonl`` on a resumed ``sweep`` and on ``consistency``, the
files a sweep or a ``--force`` checks before it replaces them) is given in turn ``/dev/zero``,
``/dev/urandom``, a FIFO with no writer, a folder, a symbolic link to ``/dev/zero``, a sparse file
beyond its kind's limit (no disk used), a socket, a symbolic link loop and /proc files whose size
says 0; the JSON and TOML ones also documents nested 40 and 10 000 deep. Every case must be exit 2
with one line on stderr naming the option or file and the reason, no traceback, within seconds and
in bounded memory.

All cases run in ONE subprocess (:data:`DRIVER`), under ``RLIMIT_AS`` = 4 GiB (an unbounded read
ends in a MemoryError within seconds instead of filling the machine) and a per-case
``signal.alarm`` (a hang is a recorded timeout, not a stuck test run); it calls
:func:`vsmpc.cli.main` in-process for each case and prints one JSON line per case, which the tests
below assert one by one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from vsmpc import reading

pytestmark = [
    pytest.mark.skipif(sys.platform != "linux", reason="FIFOs, /dev/zero, /proc and RLIMIT_AS as on Linux"),
    pytest.mark.slow,  # one subprocess, 289 cases under a memory cap, about 10 s: make test-slow, in CI
]

DEEP = 10_000
"""Far beyond Python's recursion limit: a recursive reader ends in RecursionError."""
SHALLOW = 40
"""Beyond :data:`vsmpc.reading.MAX_DEPTH` (32) but within the recursion limit: the depth check itself."""
AS_LIMIT = 4 * 2**30
TIMEOUT = 20
"""Seconds a case may take before the driver records it as hung (each takes well under one)."""

SWEEP = ["sweep", "--seeds", "0:2", "--steps", "5", "--workers", "1", "--quiet", "--out"]
"""The small sweep the driver makes first, and resumes in the sweep cases (``--out DIR`` last)."""

# Kinds of file put where vsmpc expects one, each with (a part of) the reason the error line must give.
ENDLESS = {
    "dev-zero-link": "character device",  # a symbolic link to /dev/zero
    "dev-urandom-link": "character device",
    "fifo": "FIFO",  # os.mkfifo, no writer: opening it for reading would wait for ever
    "fifo-link": "FIFO",  # a symbolic link to a FIFO elsewhere
    "folder": "folder",
    "socket": "socket",  # a bound AF_UNIX socket
    "symlink-loop": "OSError (Too many levels of symbolic links)",  # a link to itself: ELOOP, in words
    "sparse-over": "larger than",  # a sparse file one byte beyond the limit (truncate: no disk used)
}


def _kinds(what: str, garbage: str, *, zip_file: bool = False) -> dict[str, str]:
    """The kinds of file for a read site, with the reason each must give: :data:`ENDLESS`, a sparse
    file of NUL bytes just under the limit (read, then ``garbage``: not the format), links to regular
    files whose size says 0 (/proc/self/mem, where a read at 0 is EIO; /proc/self/pagemap, 256 GiB of
    page table entries), and for a ``.npz`` a zip whose directory lists 50 000 members in 2.3 MB."""
    kinds = {**ENDLESS, "sparse-under": garbage}
    if zip_file:
        kinds |= {"proc-mem-link": "BadZipFile", "proc-pagemap-link": "BadZipFile", "zip-directory": "zip directory"}
        kinds["zip-spanning"] = "BadZipFile"  # a zip64 end record of a zip spanning two disks
    else:
        kinds |= {
            "proc-mem-link": f"cannot read {what}: OSError (Input/output error)",
            "proc-pagemap-link": "larger than",
        }
    return kinds


def _case(
    cid: str,
    argv: list[str],
    expect: list[str],
    *,
    base: str | None = None,
    put: tuple[str, str] | None = None,
    limit: int = 0,
    rc: int = 2,
    api: str | None = None,
) -> dict[str, Any]:
    """One case: in a fresh folder ``{dir}`` (a copy of the driver's ``run`` or ``sweep`` folder with
    ``base``), the file ``put[0]`` replaced by a file of kind ``put[1]``, then ``main(argv)``."""
    return {"id": cid, "argv": argv, "expect": expect, "base": base, "put": put, "limit": limit, "rc": rc, "api": api}


def _cases() -> list[dict[str, Any]]:
    cases = []
    scenario_commands = {
        "run": lambda f: ["run", f, "--steps", "5", "--out", "{dir}/out", "--no-figures", "--quiet"],
        "horizon": lambda f: ["horizon", f],
        "sweep": lambda f: ["sweep", f, "--seeds", "0:1", *SWEEP[3:], "{dir}/sw"],  # one seed, --out last
    }
    # -- a scenario file (run, horizon, sweep)
    for cmd, with_scenario in scenario_commands.items():
        for dev in ("/dev/zero", "/dev/urandom"):
            cases.append(_case(f"{cmd}-scenario-{dev[5:]}", with_scenario(dev), ["scenario", dev, "character device"]))
        for kind, why in _kinds("file", "malformed TOML").items():
            cases.append(
                _case(
                    f"{cmd}-scenario-{kind}",
                    with_scenario("{dir}/s.toml"),
                    # 8 MiB of NUL bytes are read (bounded), then are not TOML: the line names the file
                    ["s.toml", why] + ([] if kind == "sparse-under" else ["scenario"]),
                    put=("s.toml", kind),
                    limit=reading.SCENARIO_BYTES,
                )
            )
    for depth in (SHALLOW, DEEP):
        for shape in ("array", "table"):
            cases.append(
                _case(
                    f"run-scenario-{shape}-nested-{depth}",
                    scenario_commands["run"]("{dir}/s.toml"),
                    ["s.toml", "nested more than 32 levels deep"],
                    put=("s.toml", f"toml-{shape}-{depth}"),
                )
            )
    # -- --noise FILE
    noise = ["run", "--steps", "5", "--noise", "{dir}/n.npz", "--out", "{dir}/out", "--no-figures", "--quiet"]
    for dev in ("/dev/zero", "/dev/urandom"):
        cases.append(
            _case(
                f"run-noise-{dev[5:]}",
                [dev if a == "{dir}/n.npz" else a for a in noise],
                ["--noise", dev, "character device"],
            )
        )
    for kind, why in _kinds("noise file", "cannot read noise file: BadZipFile", zip_file=True).items():
        cases.append(
            _case(f"run-noise-{kind}", noise, ["--noise", "n.npz", why], put=("n.npz", kind), limit=reading.NPZ_BYTES)
        )
    # -- a run folder's run.npz and summary.json (plot, animate, compare either side, replay)
    run_commands = {
        "plot": ["plot", "{dir}"],
        "animate": ["animate", "{dir}", "--quiet"],
        "compare-a": ["compare", "{dir}", "{run}", "--out", "{dir}/c.png"],
        "compare-b": ["compare", "{run}", "{dir}", "--out", "{dir}/c.png"],
        "replay": ["{dir}"],
    }
    files = {
        "run.npz": (reading.NPZ_BYTES, _kinds("run.npz", "cannot read run.npz: BadZipFile", zip_file=True)),
        "summary.json": (reading.SUMMARY_BYTES, _kinds("summary.json", "cannot read summary.json: JSONDecodeError")),
    }
    for cmd, argv in run_commands.items():
        api = "replay" if cmd == "replay" else None
        for name, (limit, kinds) in files.items():
            for kind, why in kinds.items():
                cases.append(
                    _case(
                        f"{cmd}-{name}-{kind}",
                        argv,
                        ["RUN_DIR", name, why],
                        base="run",
                        put=(name, kind),
                        limit=limit,
                        api=api,
                    )
                )
        for depth in (SHALLOW, DEEP):
            cases.append(
                _case(
                    f"{cmd}-summary.json-nested-{depth}",
                    argv,
                    ["RUN_DIR", "summary.json", "nested more than 32 levels deep"],
                    base="run",
                    put=("summary.json", f"json-{depth}"),
                    api=api,
                )
            )
        # RUN_DIR itself is not a folder
        for kind in ("dev-zero-link", "fifo", "sparse-over"):
            cases.append(
                _case(
                    f"{cmd}-run-dir-{kind}",
                    [a.replace("{dir}", "{dir}/r") if a == "{dir}" else a for a in argv],
                    ["RUN_DIR", "not a folder"],
                    put=("r", kind),
                    limit=reading.NPZ_BYTES,
                    api=api,
                )
            )
    # -- a sweep folder's sweep.json and results.jsonl (a resumed sweep, consistency)
    sweep_commands = {"sweep": [*SWEEP, "{dir}"], "consistency": ["consistency", "{dir}", "--quiet"]}
    option = {"sweep": "--out", "consistency": "SWEEP_DIR"}
    for cmd, argv in sweep_commands.items():
        for kind, why in _kinds("sweep.json", "JSONDecodeError").items():
            cases.append(
                _case(
                    f"{cmd}-sweep.json-{kind}",
                    argv,
                    [option[cmd], "sweep.json", why],
                    base="sweep",
                    put=("sweep.json", kind),
                    limit=reading.SETTINGS_BYTES,
                )
            )
        for depth in (SHALLOW, DEEP):
            cases.append(
                _case(
                    f"{cmd}-sweep.json-nested-{depth}",
                    argv,
                    [option[cmd], "sweep.json", "nested more than 32 levels deep"],
                    base="sweep",
                    put=("sweep.json", f"json-{depth}"),
                )
            )
        kinds = _kinds("results.jsonl", "corrupt row (longer than 1 MiB)")
        kinds["proc-pagemap-link"] = ""  # read line by line: whatever its first 1 MiB holds, refused
        for kind, why in kinds.items():
            by_line = kind in ("sparse-under", "proc-pagemap-link")  # a corrupt line is named by the file
            cases.append(
                _case(
                    f"{cmd}-results.jsonl-{kind}",
                    argv,
                    ["results.jsonl", why] + ([] if by_line else [option[cmd]]),
                    base="sweep",
                    put=("results.jsonl", kind),
                    limit=reading.RESULTS_BYTES,
                )
            )
        # a complete line that is not a row is a corrupt row (store.load_rows): exit 2, nothing touched
        for row in (f"row-nested-{SHALLOW}", f"row-nested-{DEEP}", "row-no-status", "row-status-null"):
            cases.append(
                _case(
                    f"{cmd}-results.jsonl-{row}",
                    argv,
                    ["results.jsonl", "line 1", "corrupt row"],
                    base="sweep",
                    put=("results.jsonl", row),
                )
            )
        # SWEEP_DIR / --out itself is not a folder
        for kind, why in {"dev-zero-link": "symbolic link", "fifo": "FIFO"}.items():
            cases.append(
                _case(
                    f"{cmd}-sweep-dir-{kind}",
                    [a.replace("{dir}", "{dir}/d") if a == "{dir}" else a for a in argv],
                    [option[cmd], "/d'", why if cmd == "sweep" else "not a folder"],
                    put=("d", kind),
                )
            )
    # the files a resumed sweep checks before rewriting them (store.check_products) and its lock
    for name in ("summary.csv", "rates.png"):
        for kind in ("dev-zero-link", "fifo", "folder"):
            cases.append(
                _case(
                    f"sweep-{name}-{kind}",
                    [*SWEEP, "{dir}"],
                    ["--out", name, "was not written by vsmpc"],
                    base="sweep",
                    put=(name, kind),
                )
            )
    for kind in ("fifo", "dev-zero-link"):
        cases.append(
            _case(
                f"sweep-lock-{kind}",
                [*SWEEP, "{dir}"],
                ["--out", ".lock", "not a regular file"],
                base="sweep",
                put=(".lock", kind),
            )
        )
    # a partial last line (a kill during a write), however deep, is cut off and its run done again
    cases.append(
        _case(
            f"sweep-results.jsonl-partial-nested-{DEEP}",
            [*SWEEP, "{dir}"],
            [],
            base="sweep",
            put=("results.jsonl", f"row-partial-{DEEP}"),
            rc=0,
        )
    )
    # -- outputs checked before they are written (plot, animate, compare, consistency): never read whole
    outputs = [
        ("plot-figure.png", ["plot", "{dir}"], "figure.png", "run"),
        ("animate-animation.gif", ["animate", "{dir}", "--quiet"], "animation.gif", "run"),
        ("compare-out", ["compare", "{dir}", "{run}", "--out", "{dir}/c.png", "--force"], "c.png", "run"),
        ("consistency-consistency.csv", ["consistency", "{dir}", "--quiet"], "consistency.csv", "sweep"),
        ("consistency-nees.png", ["consistency", "{dir}", "--quiet"], "nees.png", "sweep"),
    ]
    for cid, command, name, base in outputs:
        for kind, why in {"dev-zero-link": "symbolic link", "fifo": "FIFO"}.items():
            cases.append(_case(f"{cid}-{kind}", command, [name, why], base=base, put=(name, kind)))
    # -- the marker of a run's temporary folder next to --out (results.clean_stale): not ours, left alone
    for kind in ("fifo", "dev-zero-link", "sparse-over"):
        cases.append(
            _case(
                f"run-stale-marker-{kind}",
                ["run", "--steps", "5", "--out", "{dir}/out", "--no-figures", "--quiet"],
                [],
                put=(".out.1234/.vsmpc-partial", kind),
                limit=reading.MARKER_BYTES,
                rc=0,
            )
        )
    # -- --set values nested deep
    for depth in (SHALLOW, DEEP):
        for shape, value in (
            ("array", "[" * depth + "0.05" + "]" * depth),
            ("table", "{a=" * depth + "1" + "}" * depth),
        ):
            cases.append(
                _case(
                    f"sweep-set-{shape}-nested-{depth}",
                    ["sweep", "--seeds", "0:1", "--set", f"camera.sigma={value}", "--quiet", "--out", "{dir}/sw"],
                    ["--set camera.sigma", "nested more than 32 levels deep"],
                )
            )
    # -- files checked before they are replaced: a run folder's summary.json (run --force), a DEST
    for kind in ("dev-zero-link", "fifo", "sparse-over"):
        cases.append(
            _case(
                f"run-force-summary.json-{kind}",
                ["run", "--steps", "5", "--out", "{dir}", "--force", "--no-figures", "--quiet"],
                ["--out", "not a vsmpc run folder"],
                base="run",
                put=("summary.json", kind),
                limit=reading.SUMMARY_BYTES,
            )
        )
    for kind, why in {"dev-zero-link": "symbolic link", "fifo": "FIFO", "sparse-over": "not written by vsmpc"}.items():
        cases.append(
            _case(
                f"scenarios-copy-dest-{kind}",
                ["scenarios", "--copy", "paper", "{dir}/dest.toml", "--force"],
                ["--copy", "dest.toml", why],
                put=("dest.toml", kind),
                limit=reading.SCENARIO_BYTES,
            )
        )
    return cases


CASES = _cases()

DRIVER = r"""
import contextlib, io, json, os, resource, shutil, signal, socket, struct, sys, time, traceback
from pathlib import Path

work, as_limit, timeout = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
cases = json.loads(Path(sys.argv[4]).read_text())
resource.setrlimit(resource.RLIMIT_AS, (as_limit, as_limit))
resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.playback import replay

SWEEP = json.loads(sys.argv[5])


class Hung(BaseException):
    pass


def on_alarm(signum, frame):
    raise Hung()


signal.signal(signal.SIGALRM, on_alarm)


def rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def sparse(path, size):
    with open(path, "wb") as f:
        f.truncate(size)


def deep_json(depth):
    return "[" * depth + "]" * depth


def add_key(obj_text, value):  # a JSON object's text with one more key, however deep its value
    return obj_text.rstrip().removesuffix("}") + ',"x":' + value + "}"


def put(path, kind, limit, elsewhere):
    original = path.read_text() if kind.startswith(("json-", "row-")) else None
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() or path.is_symlink():
        path.unlink()
    if kind == "dev-zero-link":
        path.symlink_to("/dev/zero")
    elif kind == "dev-urandom-link":
        path.symlink_to("/dev/urandom")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "fifo-link":
        os.mkfifo(elsewhere)
        path.symlink_to(elsewhere.absolute())
    elif kind == "folder":
        path.mkdir()
        (path / "inside").write_text("x")
    elif kind == "socket":
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.bind(str(path))
    elif kind == "symlink-loop":
        path.symlink_to(path.name)
    elif kind == "proc-mem-link":
        path.symlink_to("/proc/self/mem")
    elif kind == "proc-pagemap-link":
        path.symlink_to("/proc/self/pagemap")
    elif kind == "zip-directory":  # the directory of 50 000 empty members, and its end record
        member = struct.pack("<4s4B4HL2L5H2L", b"PK\x01\x02", 20, 3, 20, 0, *[0] * 14)
        n = 50_000
        path.write_bytes(member * n + struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, n, n, len(member) * n, 0, 0))
    elif kind == "zip-spanning":
        locator = struct.pack("<4sLQL", b"PK\x06\x07", 0, 0, 2)
        path.write_bytes(locator + struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 1, 1, 0, 0, 0))
    elif kind == "sparse-over":
        sparse(path, limit + 1)
    elif kind == "sparse-under":
        sparse(path, min(limit, 2**30) - 1)
    elif kind.startswith("toml-"):
        _, shape, depth = kind.split("-")
        depth = int(depth)
        value = "[" * depth + "1" + "]" * depth if shape == "array" else "{a=" * depth + "1" + "}" * depth
        path.write_text(f"[simulation]\nsteps = {value}\n")
    elif kind.startswith("json-"):
        path.write_text(add_key(original, deep_json(int(kind[5:]))) + "\n")
    elif kind.startswith("row-"):
        lines = original.splitlines(keepends=True)
        row = json.loads(lines[0])
        if kind.startswith("row-nested-"):
            lines[0] = add_key(lines[0], deep_json(int(kind.rsplit("-", 1)[1]))) + "\n"
        elif kind == "row-no-status":
            del row["status"]
            lines[0] = json.dumps(row) + "\n"
        elif kind == "row-status-null":
            row["status"] = None
            lines[0] = json.dumps(row) + "\n"
        elif kind.startswith("row-partial-"):  # the last row half-written, deep
            lines[-1] = add_key(lines[-1], deep_json(int(kind.rsplit("-", 1)[1])))[:-100]  # its end never written
        path.write_text("".join(lines))
    else:
        raise ValueError(kind)


def listing(folder):
    out = []
    for p in sorted(folder.rglob("*")) if folder.is_dir() else []:
        if p.name == ".lock":
            continue
        st = p.lstat()
        out.append([str(p.relative_to(folder)), st.st_mode, st.st_size if p.is_file() and not p.is_symlink() else 0])
    return out


def call(argv, api):
    err, out = io.StringIO(), io.StringIO()
    rc, raised = None, None
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            if api == "replay":
                try:
                    replay(argv[0])
                    rc = 0
                except InputError as exc:
                    rc = 2
                    print(f"vsmpc: error: {exc}", file=sys.stderr)
            else:
                rc = main(argv)
        except Hung:
            raised = "Hung"
        except BaseException as exc:
            raised = f"{exc.__class__.__name__}: {traceback.format_exc()[-2000:]}"
    return rc, raised, err.getvalue(), out.getvalue()


# the folders the cases copy: a real run and a real finished sweep
os.chdir(work)
bases = {"run": Path("base-run"), "sweep": Path("base-sweep")}
assert main(["run", "--steps", "5", "--out", str(bases["run"]), "--no-figures", "--quiet"]) == 0
assert main(SWEEP + [str(bases["sweep"])]) == 0
print(json.dumps({"id": "setup", "rss_mib": rss_mib()}), flush=True)

for index, case in enumerate(cases):
    d = Path("c") / str(index)  # relative to the work folder: the error lines' paths are short and whole
    if case["base"]:
        shutil.copytree(bases[case["base"]], d, symlinks=True)
    else:
        d.mkdir(parents=True)
    if case["put"]:
        name, kind = case["put"]
        put(d / name, kind, case["limit"], Path("c") / f"{index}.fifo")
    before = listing(d)
    argv = [a.replace("{dir}", str(d)).replace("{run}", str(bases["run"])) for a in case["argv"]]
    rss0, t0 = rss_mib(), time.monotonic()
    signal.alarm(timeout)
    try:
        rc, raised, err, out = call(argv, case["api"])
    finally:
        signal.alarm(0)
    seconds = time.monotonic() - t0
    result = {
        "id": case["id"], "dir": str(work / d), "rc": rc, "raised": raised, "stderr": err, "stdout": out[-500:],
        "seconds": seconds, "rss_growth_mib": rss_mib() - rss0, "rss_mib": rss_mib(),
        "unchanged": listing(d) == before,
    }
    print(json.dumps(result), flush=True)
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    work = tmp_path_factory.mktemp("endless")
    spec = work / "cases.json"
    spec.write_text(json.dumps(CASES))
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-c", DRIVER, str(work), str(AS_LIMIT), str(TIMEOUT), str(spec), json.dumps(SWEEP)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=work,
    )
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines and lines[0]["id"] == "setup", proc.stderr[-3000:]
    out = {r["id"]: r for r in lines[1:]}
    out["setup"] = lines[0]
    out["_work"] = {"path": str(work), "returncode": proc.returncode, "stderr": proc.stderr[-3000:]}
    return out


def test_the_driver_ran_every_case_and_exited_cleanly(results):
    missing = [c["id"] for c in CASES if c["id"] not in results]
    assert not missing, (missing[:5], results["_work"]["stderr"])
    assert results["_work"]["returncode"] == 0, results["_work"]["stderr"]
    assert len({c["id"] for c in CASES}) == len(CASES)  # ids are unique


def test_memory_stays_bounded_over_the_whole_corpus(results):
    """Under the 4 GiB cap the driver's peak stays far below it (an endless read would reach it in seconds)."""
    peak = max(r["rss_mib"] for r in results.values() if "rss_mib" in r)
    assert peak < 1024, peak


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_each_endless_or_deep_input_is_one_line_exit_2(case, results):
    r = results[case["id"]]
    assert r["raised"] is None, r["raised"]  # no traceback, no MemoryError, no hang (Hung)
    assert r["seconds"] < 10, r["seconds"]
    assert r["rss_growth_mib"] < 256, r["rss_growth_mib"]
    assert r["rc"] == case["rc"], r
    if case["rc"] == 0:
        return
    err = r["stderr"]
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    line = err.strip()
    assert line.startswith("vsmpc: error: "), line
    for part in case["expect"]:
        assert part in line, (part, line)
    assert r["unchanged"], "the failing command touched its folder"


def test_a_partial_deep_last_row_is_cut_and_run_again(results):
    """store.load_rows: a line without its newline is a write a kill cut short, whatever it holds;
    the resumed sweep truncates it and runs that seed again, so the file holds both rows, intact."""
    r = results[f"sweep-results.jsonl-partial-nested-{DEEP}"]
    assert r["rc"] == 0 and r["raised"] is None, r
    folder = Path(r["dir"])
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    assert sorted(row["seed"] for row in rows) == [0, 1]
    assert all(row["status"] == "ok" and "x" not in row for row in rows)


@pytest.mark.parametrize("kind", ["fifo", "dev-zero-link", "sparse-over"])
def test_a_stale_marker_that_is_not_a_file_is_left_alone_and_the_run_goes_on(kind, results):
    """results.clean_stale reads the marker (a process id) of each ``.OUT.*`` folder next to --out,
    bounded: a FIFO, /dev/zero or a huge file there is not a marker of vsmpc's, and is not touched."""
    r = results[f"run-stale-marker-{kind}"]
    assert r["rc"] == 0 and r["raised"] is None, r
    folder = Path(r["dir"])
    assert (folder / "out" / "run.npz").is_file()
    assert os.path.lexists(folder / ".out.1234" / ".vsmpc-partial")

"""Compile (or load) every kernel the packaged scenarios use, before any run needs it.

:func:`run_all` flies short runs of every packaged scenario with every controller, estimator and
policy and both engines, and a large problem (the recursions and sums that take over from BLAS
above a size), so that each compiled kernel meets every signature the runs give it. The wheel's
build calls it to fill the shipped kernel cache (:mod:`vsmpc.kernel_cache`); a command calls it
before its first step, so that compiling is never counted as a step.

``python -m vsmpc.warm_up --build [FOLDER]`` fills the shipped cache (what the wheel's build runs).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path


def run_all(steps: int = 30) -> int:
    """The short runs; returns how many ran."""
    import vsmpc
    from vsmpc.backends import default_solver
    from vsmpc.scenario_file import packaged_names

    runs = 0
    for name in packaged_names():
        s = vsmpc.load(name)
        solver = default_solver(s)
        for est in ("paper", "kalman"):
            for selection, search in (("paper", False), ("lookahead", True), ("round-robin", False), ("greedy", False)):
                scen = s.with_(
                    estimator=dataclasses.replace(s.estimator, kind=est),
                    controller=dataclasses.replace(s.controller, selection=selection, search=search),
                )
                for engine in ("auto", "python"):
                    vsmpc.simulate(scen, seed=0, steps=steps, solver=solver, engine=engine)
                    runs += 1
            for controller in ("round-robin", "greedy"):
                vsmpc.simulate(
                    s.with_(estimator=dataclasses.replace(s.estimator, kind=est)),
                    seed=0,
                    steps=steps,
                    controller=controller,
                )
                runs += 1
    from vsmpc.fleet.file import load as load_fleet
    from vsmpc.fleet.loop import FleetLoop
    from vsmpc.fleet.scenario import ASSIGNMENTS, FleetScenario
    from vsmpc.scenario_file import fleet_names

    for name in fleet_names():  # the compiled fleet loop (vsmpc.fleet.engine) with every assignment
        fleet = load_fleet(name)
        assert isinstance(fleet, FleetScenario)
        for assignment in ASSIGNMENTS:
            FleetLoop(fleet, seed=0, steps=steps, assignment=assignment).run()
            runs += 1
    from vsmpc.scenario import Robot

    paper = vsmpc.paper_scenario()  # large: the compiled recursions and sums beyond BLAS's sizes
    robots = tuple(Robot(r.position, r.sigma, r.gain, r.trajectory) for r in paper.robots * 25)
    vsmpc.simulate(paper.with_(robots=robots), horizon=200, seed=0, steps=3)
    return runs + 1


def build(folder: Path) -> int:
    """Compile every kernel the packaged scenarios use into ``folder`` (the wheel's shipped cache); returns the
    number of entries written."""
    from vsmpc import kernel_cache

    os.environ["VSMPC_CACHE_DIR"] = str(folder)
    kernel_cache.writable_dir.cache_clear()
    folder.mkdir(parents=True, exist_ok=True)
    run_all()
    return len(list(folder.glob("*.nbc")))


def main(argv: list[str] | None = None) -> int:
    """``python -m vsmpc.warm_up --build [FOLDER]``: fill the shipped cache (default ``vsmpc/_kernels``)."""
    import argparse

    from vsmpc.kernel_cache import SHIPPED

    parser = argparse.ArgumentParser(prog="python -m vsmpc.warm_up", description=main.__doc__)
    parser.add_argument("--build", nargs="?", const=str(SHIPPED), default=None, metavar="FOLDER")
    args = parser.parse_args(argv)
    if args.build is None:
        parser.print_help()
        return 2
    n = build(Path(args.build))
    print(f"wrote {n} compiled kernels into {args.build}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

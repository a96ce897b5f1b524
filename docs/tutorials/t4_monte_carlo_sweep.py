"""
A Monte Carlo sweep and its rates
=================================

The same sweep as ``vsmpc sweep --seeds 0:40 --horizon 1,22``, from Python: every cell runs every
seed (the same seed gives the same noise in every cell), rows are written to a folder that a second
call resumes, and the summary has 95 % Wilson intervals.
"""

# %%
import os
import tempfile
from pathlib import Path

import vsmpc
from vsmpc.stats import format_table, rates_figure
from vsmpc.sweep import Sweep, parse_seeds, run_sweep

seeds = "0:4" if os.environ.get("VSMPC_SMOKE") else "0:40"
sweep = Sweep(vsmpc.paper_scenario(), seeds=parse_seeds(seeds), horizons=(1, 22))
with tempfile.TemporaryDirectory() as tmp:
    outcome = run_sweep(sweep, Path(tmp) / "sweep", workers=1)
print(format_table(outcome.table, ["horizon", "solver"], 3))

# %%
# Success and strict rates per horizon, with their intervals:
fig = rates_figure(outcome.table, [("horizon", [1, 22])], "paper scenario")
fig  # noqa: B018 (the value of a notebook cell is shown: this figure)

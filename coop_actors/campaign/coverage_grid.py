"""``coop faults coverage``: the built-in grid, one campaign per scenario, and what all of it walked."""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path

from coop_actors.campaign.commands import console_for, report
from coop_actors.campaign.coverage import GRID, MIN_WALKS, coverage_csv, coverage_rows, coverage_table
from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.report import CampaignProgress
from coop_actors.campaign.runner import default_workers, run_campaign
from coop_actors.campaign.settings import campaign_plan
from coop_actors.exits import exit_code
from coop_actors.scenarios import resolve_scenario
from protocol.notation import parse_seeds

__all__ = ["run_coverage_grid"]


def run_coverage_grid(ns: argparse.Namespace) -> int:
    """``coop faults coverage``: the built-in grid, one campaign per scenario under DIR, and the coverage table."""
    seeds = parse_seeds(ns.seeds)
    out = Path(ns.out)
    records: list[RunRecord] = []
    t0 = time.monotonic()
    for i, (name, losses, robots, kills) in enumerate(GRID):
        sc = resolve_scenario(name)
        plan = campaign_plan(name, sc, seeds, losses, kills=kills, robots=robots)
        with CampaignProgress(f"coverage {i + 1}/{len(GRID)}: {name}") as prog:
            result = asyncio.run(
                run_campaign(
                    plan,
                    sc,
                    out / f"{i}-{name}",
                    ns.workers or default_workers(),
                    ns.resume,
                    False,
                    None,
                    prog.start,
                    prog.record,
                    "fork",
                    ns.engine,
                )
            )
        records.extend(result.records)
        if not ns.json:
            report(result.records, name, out / f"{i}-{name}", False)
    con = console_for(ns.json)
    con.print(coverage_table(records, f"coverage: {len(records)} runs of {len(GRID)} campaigns"))
    (out / "coverage.csv").write_text(coverage_csv(records))
    took = time.monotonic() - t0
    short = [p for p, n, _ in coverage_rows(records) if n < MIN_WALKS]
    sys.stderr.write(f"{len(records)} runs in {took:.0f} s; coverage {out / 'coverage.csv'}\n")
    if short:
        sys.stderr.write(f"walked under {MIN_WALKS} times: {', '.join(short)}\n")
    bug = any(r.run_class == "bug" for r in records)
    return exit_code(failed=False, violations=bug)

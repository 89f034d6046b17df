"""The handlers of ``coop faults``: campaign, replay, shrink, beacons."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import importlib.util
import json
import os
import sys
import time
from functools import partial
from pathlib import Path

import msgspec
from rich.console import Console

from coop_actors.campaign.cluster_jobs import (
    ClusterError,
    ClusterOptions,
    check_fleets_per_worker,
    job_of,
    parse_address,
)
from coop_actors.campaign.context import context_of
from coop_actors.campaign.coverage import coverage_csv, coverage_table
from coop_actors.campaign.plots import plot_beacons, plot_campaign
from coop_actors.campaign.records import RunRecord, find_record, load_records, make_record, results_path
from coop_actors.campaign.report import CampaignProgress, render_table
from coop_actors.campaign.runner import OpenRemote, default_workers, run_campaign, run_fleet, run_timeout_for
from coop_actors.campaign.settings import (
    Plan,
    RunSpec,
    Setting,
    campaign_plan,
    coop_run_argv,
    fault_plan,
    run_key,
    scenario_digest,
)
from coop_actors.campaign.stats import SettingSummary, summarise, summary_csv
from coop_actors.exits import EXIT_FAILED, EXIT_OK, EXIT_VIOLATIONS, exit_code, verdict_fields
from coop_actors.spawners import SpawnMode
from coop_actors.wording import count
from protocol.errors import ScenarioError
from protocol.notation import (
    format_radio,
    parse_list,
    parse_positive,
    parse_probability,
    parse_radio,
    parse_range,
    parse_seeds,
)
from protocol.scenario import Scenario

__all__ = ["beacons", "campaign", "console_for", "replay", "report", "shrink"]


def _robot_points(values: list[str] | None) -> list[tuple[str, ...]] | None:
    """Each --robot value as one point of the axis: its ';'-separated specs (none: no robot faults)."""
    if not values:
        return None
    return [() if v.strip() == "none" else tuple(p.strip() for p in v.split(";") if p.strip()) for v in values]


def console_for(to_stderr: bool) -> Console:
    stream = sys.stderr if to_stderr else sys.stdout
    # A file or pipe gets a wide table instead of rich's 80 columns.
    return Console(file=stream, width=None if stream.isatty() else 200)


def _workers(n: int | None) -> int:
    if n is not None and n < 1:
        raise ScenarioError(f"--workers: {n} must be >= 1")
    return n or default_workers()


def report(records: list[RunRecord], name: str, out: Path, as_json: bool) -> list[SettingSummary]:
    summaries = summarise(records)
    con = console_for(as_json)
    con.print(render_table(summaries, f"{name}: {len(records)} runs"))
    failing = sorted((r for r in records if not r.ok), key=lambda r: r.run_class != "bug")  # bugs first
    bugs = sum(r.run_class == "bug" for r in records)
    con.print(
        f"{count(bugs, 'bug run')}, {sum(r.run_class == 'fault-explained' for r in records)} fault-explained;"
        " a bug is a safety violation or a task failing in a fair setting (no partition or kill in its way,"
        " loss below 1)",
        markup=False,
        highlight=False,
    )
    for r in failing[:5]:
        why = ", ".join(f"{f.creature} {f.cause}" for f in r.failures) or r.outcome
        checkers = ", ".join(f"{v.checker}@{v.tick}" for v in r.verdicts if not v.ok)
        line = f"  {r.run_class} {r.key} ({r.setting}, seed {r.seed}): {why}"
        con.print(line + (f"; checkers {checkers}" if checkers else ""), markup=False, highlight=False)
        con.print(f"    {r.reproduce}", markup=False, highlight=False, soft_wrap=True)
    if len(failing) > 5:
        con.print(f"  ... and {len(failing) - 5} more failing runs in results.jsonl", markup=False)
    if as_json:
        # Each setting's own verdict (3 when one of its runs is a bug); the campaign exits with the worst.
        for s in summaries:
            code = EXIT_VIOLATIONS if s.bugs else EXIT_OK
            sys.stdout.write(json.dumps({**s.to_json(), **verdict_fields(code)}) + "\n")
        sys.stdout.flush()
    (out / "summary.csv").write_text(summary_csv(summaries))
    if records:
        con.print(coverage_table(records, f"{name}: what {len(records)} runs walked"))
        (out / "coverage.csv").write_text(coverage_csv(records))
    plots = plot_campaign(records, summaries, out, name) if records else []
    con.print(
        f"results {results_path(out)}  summary {out / 'summary.csv'}  plots {' '.join(p.name for p in plots)}",
        markup=False,
        highlight=False,
    )
    return summaries


def campaign(ns: argparse.Namespace) -> int:
    """``coop faults SCENARIO ...``."""
    from coop_actors.scenarios import resolve_scenario

    sc = resolve_scenario(ns.scenario)
    plan = campaign_plan(
        ns.scenario,
        sc,
        parse_seeds(ns.seeds),
        parse_list(ns.loss, "--loss", parse_probability) if ns.loss is not None else None,
        parse_list(ns.latency, "--latency", partial(parse_range, maximum=1000)) if ns.latency is not None else None,
        parse_list(ns.dup, "--dup", parse_probability) if ns.dup is not None else None,
        ns.partition,
        ns.kill,
        ns.max_ticks,
        parse_list(ns.reorder, "--reorder", parse_probability) if ns.reorder is not None else None,
        ns.kind,
        _robot_points(ns.robot),
    )
    cluster = _cluster_options(ns)
    if ns.secure is not None:
        plan = dataclasses.replace(plan, secure=_secure_folder(ns, sc, cluster))
    workers = _workers(ns.workers) if cluster is None else 0
    out = Path(ns.out)
    t0 = time.monotonic()
    where = f"{workers} workers" if cluster is None else f"cluster {cluster.address}"
    with CampaignProgress(f"{sc.name}, {where}") as prog:
        result = asyncio.run(
            run_campaign(
                plan,
                sc,
                out,
                workers,
                ns.resume,
                ns.trace and ns.engine == "fleet",
                ns.run_timeout,
                prog.start,
                prog.record,
                ns.spawn,
                ns.engine,
                _opener(cluster, plan, sc, ns.spawn) if cluster is not None else None,
            )
        )
    report(result.records, sc.name, out, ns.json)
    if result.unreadable:
        sys.stderr.write(f"{results_path(out)}: {result.unreadable} lines are not a run record; skipped\n")
    took = time.monotonic() - t0
    sys.stderr.write(
        f"{result.ran} runs in {took:.0f} s ({60 * result.ran / took:.1f} runs/min), {result.skipped} already done\n"
        if took > 0
        else ""
    )
    if result.interrupted:
        sys.stderr.write(
            f"interrupted: {len(result.records)} of {result.planned} runs are in {results_path(out)}; "
            "run the same command with --resume to finish\n"
        )
    bug = any(r.run_class == "bug" for r in result.records)
    return exit_code(failed=result.interrupted, violations=bug)


def _secure_folder(ns: argparse.Namespace, sc: Scenario, cluster: ClusterOptions | None) -> str:
    """--secure, checked: a folder with every role's key, for fleets on this machine."""
    from coop_actors.keys import check_folder, roles_of

    if ns.engine != "fleet":
        raise ScenarioError("--secure: the in-process engine has no bus to secure; drop --engine inproc")
    if cluster is not None:
        raise ScenarioError("--secure: not with --cluster (each worker would need the keys); run it locally")
    folder = os.path.abspath(str(ns.secure))
    check_folder(Path(folder), roles_of([c.name for c in sc.creatures]))
    return folder


def _cluster_options(ns: argparse.Namespace) -> ClusterOptions | None:
    """--cluster and --fleets-per-worker, checked (the local pool's options do not mix with them)."""
    fleets = check_fleets_per_worker(getattr(ns, "fleets_per_worker", None))
    if ns.cluster is None:
        if fleets is not None:
            raise ScenarioError("--fleets-per-worker: only with --cluster (locally, --workers)")
        return None
    if getattr(ns, "engine", "fleet") != "fleet":
        raise ScenarioError("--cluster: runs real fleets; --engine inproc runs on this machine only")
    if getattr(ns, "workers", None) is not None:
        raise ScenarioError("--workers: with --cluster its workers decide; use --fleets-per-worker")
    return ClusterOptions(parse_address(ns.cluster), fleets)


def _need_dask() -> None:
    """The cluster module needs Dask's distributed (the cluster extra), which the local pool does without."""
    if importlib.util.find_spec("distributed") is None:
        raise ClusterError("--cluster needs Dask's distributed: pip install '.[cluster]'")


def _opener(cluster: ClusterOptions, plan: Plan, sc: Scenario, spawn: SpawnMode) -> OpenRemote:
    _need_dask()
    from coop_actors.campaign.cluster import opener

    return opener(cluster, plan, sc, spawn)


def _recorded(ns: argparse.Namespace) -> tuple[RunRecord, Scenario]:
    from coop_actors.scenarios import resolve_scenario

    path = results_path(ns.dir)
    if not path.exists():
        raise ScenarioError(f"{ns.dir}: no results.jsonl")
    rec = find_record(load_records(path), ns.run)
    return rec, resolve_scenario(rec.scenario)


def _rerun(rec: RunRecord, sc: Scenario, s: Setting, cluster: ClusterOptions | None = None) -> RunRecord:
    """Run one setting with the recorded run's scenario, seed and tick limit (on the cluster, if given)."""
    max_ticks = rec.max_ticks
    timeout = run_timeout_for(max_ticks or sc.max_ticks)
    if cluster is not None:
        _need_dask()
        from coop_actors.campaign.cluster import rerun_on_cluster

        plan = campaign_plan(rec.scenario, sc, [rec.seed], max_ticks=max_ticks)
        res = rerun_on_cluster(cluster, plan, sc, job_of(plan, sc, s, rec.seed, False, timeout))
    else:
        argv = coop_run_argv(rec.scenario, s, rec.seed, max_ticks, base=sc.faults)
        res = asyncio.run(run_fleet(argv, timeout))
    # A shrunk setting is another run than the recorded one, so it gets a key of its own.
    # The key hashes the scenario's content, as a campaign's own keys do, so a shrunk run resumes like any.
    spec = RunSpec(s, rec.seed, run_key(scenario_digest(sc), s, rec.seed, max_ticks), 0)
    ctx = context_of(sc, fault_plan(sc.faults, s), max_ticks)
    return make_record(
        spec,
        rec.scenario,
        max_ticks,
        res.summary,
        ctx,
        0,
        res.exit_code,
        res.wall_s,
        res.stderr[-500:],
        timed_out=res.timed_out,
    )


def replay(ns: argparse.Namespace) -> int:
    """``coop faults replay DIR RUN``: rerun a recorded run and compare trace digests."""
    cluster = _cluster_options(ns)
    rec, sc = _recorded(ns)
    new = _rerun(rec, sc, rec.settings, cluster)
    same = bool(new.trace_digest) and new.trace_digest == rec.trace_digest
    # A replay's task is to reproduce: 1 when the digests differ, even for a run whose own tasks failed
    # (a reproduced failure is a good replay); violations in the replayed run still win.
    broken = [v.checker for v in new.verdicts if not v.ok and v.kind == "safety"]
    code = exit_code(failed=not same, violations=bool(broken))
    if ns.json:
        doc = {"key": rec.key, "recorded": rec.trace_digest, "replayed": new.trace_digest, "match": same}
        sys.stdout.write(json.dumps({**doc, "violations": broken, **verdict_fields(code)}) + "\n")
    else:
        sys.stdout.write(f"run {rec.key}  {rec.setting}  seed {rec.seed}\n")
        sys.stdout.write(f"recorded digest {rec.trace_digest}\nreplayed digest {new.trace_digest}\n")
        sys.stdout.write(("match" if same else "MISMATCH") + f"\nreproduce: {new.reproduce}\n")
        if broken:
            sys.stdout.write(f"checker violations in the replayed run: {', '.join(broken)}\n")
    return code


def _why(r: RunRecord) -> str:
    parts = [f"{f.creature} {f.cause}" for f in r.failures] + r.failed_checkers
    return ", ".join(parts) or "ok"


def shrink(ns: argparse.Namespace) -> int:
    """``coop faults shrink DIR RUN``: the smallest fault schedule that still fails the same way."""
    from coop_actors.campaign.shrink import same_failure
    from coop_actors.campaign.shrink import shrink as shrink_setting

    cluster = _cluster_options(ns)
    rec, sc = _recorded(ns)
    if rec.ok:
        raise ScenarioError(f"run {rec.key} did not fail: nothing to shrink")
    original = rec.settings
    err = sys.stderr
    err.write(f"shrinking {rec.key} ({count(original.fault_count, 'fault')}): {_why(rec)}\n")
    again = _rerun(rec, sc, original, cluster)
    if not same_failure(rec, again):
        err.write(f"the run does not fail the same way when rerun ({_why(again)}): not shrinkable\n")
        return EXIT_FAILED
    commands = {original: again.reproduce}

    def fails(s: Setting) -> bool:
        r = _rerun(rec, sc, s, cluster)
        commands[s] = r.reproduce
        verdict = same_failure(rec, r)
        err.write(f"  {'still fails' if verdict else 'passes    '}  {s.label}  ({_why(r)})\n")
        return verdict

    result = shrink_setting(original, fails, ns.max_runs)
    smallest = result.smallest
    if ns.json:
        doc = {
            "key": rec.key,
            "original": commands[original],
            "smallest": commands[smallest],
            "faults_before": original.fault_count,
            "faults_after": smallest.fault_count,
            "runs": result.runs + 1,
            "steps": [{"what": s.what, "setting": s.setting.to_json(), "fails": s.fails} for s in result.steps],
        }
        sys.stdout.write(json.dumps(doc) + "\n")
    else:
        sys.stdout.write(f"original ({count(original.fault_count, 'fault')}): {commands[original]}\n")
        sys.stdout.write(f"smallest ({count(smallest.fault_count, 'fault')}): {commands[smallest]}\n")
        sys.stdout.write(f"{count(result.runs + 1, 'run')}\n")
    return EXIT_OK


def beacons(ns: argparse.Namespace) -> int:
    """``coop faults beacons``: the paper's beacon-placement experiment."""
    from coop_actors.campaign.beacon_runs import render_beacons, run_beacons, write_beacons

    if ns.layouts < 1:
        raise ScenarioError(f"--layouts: {ns.layouts} must be >= 1")
    ns.vision_ranges = sorted(parse_list(ns.vision_ranges, "--vision-ranges", parse_positive))
    ns.radio = parse_radio(ns.radio) if ns.radio is not None else None
    out = Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    workers = _workers(ns.workers)
    t0 = time.monotonic()
    with CampaignProgress(f"beacons, {workers} workers") as prog:
        results = run_beacons(ns, workers, out, prog)
    rows = write_beacons(results, out)
    plot = plot_beacons(rows, out / "beacons.png", f"Figure 1's co-op, one retrieval per layout ({ns.layouts} layouts)")
    con = console_for(ns.json)
    ranges = ", ".join(f"{v:g}" for v in ns.vision_ranges)
    radio = f", radio {format_radio(ns.radio)}" if ns.radio is not None else ""
    con.print(render_beacons(rows, f"beacons: {ns.layouts} layouts, vision ranges {ranges}{radio}, seed {ns.seed}"))
    con.print(f"results {out / 'beacons.jsonl'}  table {out / 'beacons.csv'}  plot {plot}", markup=False)
    sys.stderr.write(f"{len(results)} retrievals in {time.monotonic() - t0:.0f} s ({ns.engine})\n")
    if ns.json:
        for row in rows:
            sys.stdout.write(msgspec.json.encode(row).decode() + "\n")
    return EXIT_OK

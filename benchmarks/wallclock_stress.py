"""Wall-clock runs under stress: is every late RF copy the machine's doing, and nothing else wrong?

    python benchmarks/wallclock_stress.py [--runs 50] [--hz 30] [--hogs 2] [--no-page]

Each run is `coop run paper --seed N --realtime HZ`, audited as every run is, while the machine is
made as busy as a user's can be: CPU hogs on every core (started and stopped by pid), one `coop view`
following every run with a page open in headless chromium, and live commands from the operator in
each run (every link's faults changed, a beacon killed and restarted, then the faults cleared).

A wall-clock run promises (docs/view.md, "Wall-clock runs"): no RF copy is handed over before it is due
or more often than the injector decided; a copy is handed over at its due tick if its receiver holds it
when it acts on that tick, else at the first tick it acts on after it arrives, and then only if the
receiver acted without it after waiting its RF deadline. Such a copy is reported `late`, with that
cause; anything else is a violation. Prints every run, then the totals; exits 1 on any violation.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from bench_view import COOP, start_view, stop

HOG = "while True: pass"


def _command(env: dict[str, str], *args: str) -> int:
    return subprocess.run([*COOP, *args], env=env, capture_output=True, timeout=60).returncode


def _registered(pid: int, timeout_s: float = 60.0) -> None:
    """Return once the launcher pid has registered its run (so an operator command can find it)."""
    from coop_actors.operator import live_runs

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(info.get("pid") == pid for info in live_runs().values()):
            return
        time.sleep(0.05)  # a polling interval: the registry is a folder of files
    raise SystemExit(f"the run of launcher {pid} did not register within {timeout_s:g} s")


def _one(seed: int, hz: float, env: dict[str, str], work: Path) -> dict[str, Any]:
    """One realtime paper run with live operator and fault commands; its summary."""
    run = subprocess.Popen(
        [
            *COOP,
            "run",
            "paper",
            "--seed",
            str(seed),
            "--realtime",
            str(hz),
            "--no-trace",
            "--json",
            "--workdir",
            str(work),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    refused: list[str] = []  # a command that came after the run ended is refused: that is no fault of the run
    try:
        _registered(run.pid)
        time.sleep(1.0)  # a user's pace once the run is live (the wait above is the synchronisation)
        for args in (
            ("world", "faults", "--loss", "0.2", "--latency", "1..2"),
            ("cmd", "kill", "b2"),
            ("cmd", "restart", "b2"),
            ("world", "faults", "--loss", "0"),
        ):
            if _command(env, *args) != 0:
                refused.append(" ".join(args))
            time.sleep(0.5)
        out, _ = run.communicate(timeout=300)
    finally:
        stop(run)
    doc: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    doc["refused_commands"] = refused
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--hz", type=float, default=30.0, help="ticks a second of each run (--realtime)")
    ap.add_argument("--hogs", type=int, default=os.cpu_count() or 2, help="busy-looping processes beside the runs")
    ap.add_argument("--no-page", action="store_true", help="no view and no browser page")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # a SIGTERM still stops the hogs, view and browser
    chromium = shutil.which("chromium")
    if not args.no_page and chromium is None:
        raise SystemExit("chromium is not installed (apt-get install chromium), or pass --no-page")
    rows: list[dict[str, Any]] = []
    causes: Counter[str] = Counter()
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="wallclock-") as tmp:
        os.environ["XDG_RUNTIME_DIR"] = tmp  # the view, the commands and this script see these runs alone
        env = dict(os.environ)
        hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(args.hogs)]
        view = page = pw = browser = None
        try:
            if not args.no_page:
                from playwright.sync_api import sync_playwright

                view, url = start_view(["--scenario", "paper"], env)
                pw = sync_playwright().start()
                browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                page.goto(url)
            for i in range(args.runs):
                doc = _one(i + 1, args.hz, env, Path(tmp) / f"run{i + 1}")
                rf = doc["checks"]["rf_delivery"]
                audit = {k: v["count"] for k, v in doc["checks"]["audit"].items() if v["count"]}
                violations = rf["count"] + doc["checks"]["safety"]["count"] + sum(audit.values())
                for late in rf.get("late", []):
                    why = "its sender's act came late" if "sender's act" in late["detail"] else "its receiver gave up"
                    causes[why + (" (and the receiver skipped ticks)" if "skipped" in late["detail"] else "")] += 1
                row = {
                    "seed": i + 1,
                    "ticks": doc["ticks"],
                    "outcome": doc["outcome"],
                    "late": rf.get("late_count", 0),
                    "late_acts": doc["world"]["late_acts"],
                    "missed_ticks": sum(c["missed_ticks"] for c in doc["counters"].values()),
                    "violations": violations,
                    "by": audit,
                    "refused": doc["refused_commands"],
                }
                rows.append(row)
                print(
                    f"seed {row['seed']:3d}  {row['ticks']:4d} ticks  {row['outcome']:9s}  late {row['late']:3d}"
                    f"  late acts {row['late_acts']:3d}  violations {violations}"
                    + (f" {audit} {rf['violations'][:1]}" if violations else "")
                    + (f"  refused: {'; '.join(row['refused'])}" if row["refused"] else ""),
                    flush=True,
                )
        finally:
            if browser is not None:
                browser.close()
            if pw is not None:
                pw.stop()
            if view is not None:
                stop(view)
            for h in hogs:
                h.kill()
                h.wait()
    bad = [r for r in rows if r["violations"]]
    print(
        f"\n{len(rows)} realtime runs at {args.hz:g} Hz, {args.hogs} CPU hogs,"
        f" {'no page' if args.no_page else 'the view and a page open'}, live commands in each"
        f" ({sum(len(r['refused']) for r in rows)} refused); {time.monotonic() - started:.0f} s"
    )
    print(f"ticks: {sum(r['ticks'] for r in rows)} in all, median {statistics.median(r['ticks'] for r in rows):.0f}")
    print(f"outcomes: {dict(Counter(r['outcome'] for r in rows))}")
    late_runs = sum(1 for r in rows if r["late"])
    print(f"late RF copies: {sum(r['late'] for r in rows)} in {late_runs} runs; by cause {dict(causes)}")
    print(f"late acts: {sum(r['late_acts'] for r in rows)}; missed ticks: {sum(r['missed_ticks'] for r in rows)}")
    print(f"runs with a violation: {len(bad)}" + (f" (seeds {[r['seed'] for r in bad]})" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Per-setting summaries of a campaign's records: success with a Wilson interval, ticks, messages, help, hops."""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.settings import Setting

__all__ = ["CSV_FIELDS", "SettingSummary", "percentile", "summarise", "summary_csv", "wilson"]


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default); (0, 1) when n is 0."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # Rounding can put a bound a hair inside p at p = 0 or 1; the interval always holds the rate.
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def percentile(values: Sequence[float], q: float) -> float | None:
    """The q-th percentile (0..100) by linear interpolation between closest ranks; None for no values."""
    if not values:
        return None
    xs = sorted(values)
    pos = (len(xs) - 1) * q / 100.0
    lo, hi = math.floor(pos), math.ceil(pos)
    return float(xs[lo] + (xs[hi] - xs[lo]) * (pos - lo))


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


@dataclass(slots=True)
class SettingSummary:
    """One fault setting over all its seeds."""

    label: str
    settings: Setting
    runs: int = 0
    successes: int = 0
    task_failures: int = 0
    violations: int = 0
    bugs: int = 0  # failing runs the co-op is to blame for (coop_actors.campaign.fairness)
    explained: int = 0  # failing runs its faults explain
    unreproducible: int = 0
    ticks_ok: list[int] = field(default_factory=list)
    rf_sent: list[int] = field(default_factory=list)
    rf_lost: list[int] = field(default_factory=list)
    help_requests: list[int] = field(default_factory=list)
    hops: list[float] = field(default_factory=list)
    causes: Counter[str] = field(default_factory=Counter)
    checkers: Counter[str] = field(default_factory=Counter)

    @property
    def failures(self) -> int:
        return self.runs - self.successes

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else 0.0

    def to_json(self) -> dict[str, Any]:
        """The JSON object ``coop faults --json`` prints for this setting."""
        lo, hi = wilson(self.successes, self.runs)
        return {
            "setting": self.label,
            **self.settings.to_json(),
            "runs": self.runs,
            "successes": self.successes,
            "failures": self.failures,
            "success_rate": round(self.success_rate, 4),
            "ci95": [round(lo, 4), round(hi, 4)],
            "task_failures": self.task_failures,
            "checker_failures": self.violations,
            "bugs": self.bugs,
            "fault_explained": self.explained,
            "not_reproducible": self.unreproducible,
            "median_ticks": percentile(self.ticks_ok, 50),
            "p90_ticks": percentile(self.ticks_ok, 90),
            "rf_sent_mean": _round(_mean(self.rf_sent)),
            "rf_lost_mean": _round(_mean(self.rf_lost)),
            "help_requests_mean": _round(_mean(self.help_requests)),
            "locate_hops_mean": _round(_mean(self.hops)),
            "causes": dict(self.causes.most_common()),
            "checkers": dict(self.checkers.most_common()),
        }


def _round(x: float | None, nd: int = 2) -> float | None:
    return None if x is None else round(x, nd)


def summarise(records: Iterable[RunRecord]) -> list[SettingSummary]:
    """Group run records by setting (in first-seen order) and summarise each group."""
    groups: dict[str, SettingSummary] = {}
    for r in records:
        s = groups.get(r.setting)
        if s is None:
            s = groups[r.setting] = SettingSummary(r.setting, r.settings)
        s.runs += 1
        if r.ok:
            s.successes += 1
            s.ticks_ok.append(r.ticks)
        if r.failures:
            s.task_failures += 1
        s.bugs += r.run_class == "bug"
        s.explained += r.run_class == "fault-explained"
        s.unreproducible += not r.reproducible
        if r.failed_checkers:
            s.violations += 1
            s.checkers.update(r.failed_checkers)
        s.rf_sent.append(r.counters.rf_sent)
        s.rf_lost.append(r.counters.rf_dropped + r.counters.rf_missing)
        s.help_requests.append(r.help_requests)
        s.hops.extend(float(h) for h in r.locate_hops)
        s.causes.update(f.cause for f in r.failures)
        if r.outcome in ("error", "startup_failed", "harness_timeout"):
            s.causes["run_error"] += 1
    return list(groups.values())


CSV_FIELDS = (
    "setting",
    "loss",
    "latency",
    "dup",
    "reorder",
    "kinds",
    "partitions",
    "kills",
    "runs",
    "successes",
    "failures",
    "success_rate",
    "ci95_lo",
    "ci95_hi",
    "task_failures",
    "checker_failures",
    "bugs",
    "fault_explained",
    "not_reproducible",
    "median_ticks",
    "p90_ticks",
    "rf_sent_mean",
    "rf_lost_mean",
    "help_requests_mean",
    "locate_hops_mean",
    "causes",
    "checkers",
)


def summary_csv(summaries: Iterable[SettingSummary]) -> str:
    """summary.csv: one row per setting (lists joined with ';', causes as cause=count)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    for s in summaries:
        d = s.to_json()
        lo, hi = s.settings.latency
        w.writerow(
            {
                **{k: d.get(k) for k in CSV_FIELDS if k in d},
                "latency": f"{lo}..{hi}",
                "reorder": s.settings.reorder,
                "kinds": ";".join(s.settings.kinds),
                "partitions": ";".join(s.settings.partitions),
                "kills": ";".join(s.settings.kills),
                "ci95_lo": d["ci95"][0],
                "ci95_hi": d["ci95"][1],
                "causes": ";".join(f"{k}={v}" for k, v in d["causes"].items()),
                "checkers": ";".join(f"{k}={v}" for k, v in d["checkers"].items()),
            }
        )
    return buf.getvalue()

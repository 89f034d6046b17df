"""`coop faults coverage`: the built-in grid runs every campaign and says what all of it walked."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from fleet import COOP

from coop_actors.audit.coverage import PROBES
from coop_actors.campaign.coverage import GRID

pytestmark = pytest.mark.integration


def test_the_coverage_grid_with_one_seed_writes_every_probe_and_names_those_walked_too_rarely(tmp_path: Path) -> None:
    out = tmp_path / "cov"
    proc = subprocess.run(
        [*COOP, "faults", "coverage", "--seeds", "1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]  # no bug run on the grid
    rows = [line.split(",") for line in (out / "coverage.csv").read_text().splitlines()[1:]]
    walked = {probe: int(n) for probe, n, _runs in rows}
    assert set(PROBES) <= set(walked)
    assert sum(1 for p in PROBES if walked[p] > 0) >= len(PROBES) - 3  # one seed of the grid walks nearly all
    assert any(p.startswith("robot ") and n > 0 for p, n in walked.items())
    campaigns = sorted(d.name for d in out.iterdir() if d.is_dir())
    assert len(campaigns) == len(GRID) and all((out / d / "results.jsonl").exists() for d in campaigns)
    rarely = [p for p, n in walked.items() if n < 10]
    if rarely:  # the grid promises ten walks of each only with its default seeds; it says which fell short
        assert f"walked under 10 times: {', '.join(rarely)}" in proc.stderr

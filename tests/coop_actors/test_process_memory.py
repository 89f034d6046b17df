"""A creature reports its proportional set size as it leaves: what N such processes really cost."""

from __future__ import annotations

import resource
from pathlib import Path

from coop_actors.process import pss_kb


def test_the_proportional_set_size_is_positive_and_at_most_the_peak_resident_set() -> None:
    pss = pss_kb()
    assert 0 < pss <= resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def test_a_kernel_that_does_not_say_gives_zero_not_an_error(tmp_path: Path) -> None:
    assert pss_kb(str(tmp_path / "missing")) == 0
    garbled = tmp_path / "smaps_rollup"
    garbled.write_bytes(b"Rss: 100 kB\nPss: lots kB\n")
    assert pss_kb(str(garbled)) == 0
    garbled.write_bytes(b"Rss:  4 kB\nPss:   1234 kB\n")
    assert pss_kb(str(garbled)) == 1234

"""A process's CPU a tick, by where it goes: a sampling profile of its main thread beside its threads' CPU.

``COOP_SAMPLE=DIR`` makes every creature, world and recorder process run under pyinstrument's sampler
(``coop_actors.roles.run_role``) and write ``DIR/<role>.txt`` (the call tree) and ``DIR/<role>.json``:
the main thread's and the whole process's CPU seconds, and the sampled seconds of each source file.
`split` turns one of those into CPU seconds by kind of work. Zenoh's own threads (its Rust runtime and
the callbacks that hand samples to the loop) are the process's CPU beyond its main thread's.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from protocol.errors import CoopError

__all__ = ["KINDS", "kind_of", "sampled", "split"]

T = TypeVar("T")
SAMPLE_NEEDS = "COOP_SAMPLE needs pyinstrument"
INTERVAL_S = 0.0002  # 5 kHz: a tick of a few milliseconds gets a dozen samples

# What each kind of work is, by the file a sample's innermost Python frame is in (first match wins).
# "work" is the role's own: a creature's brain and budgeted loop, the world's step and sensing, the recorder's file.
_WORK = (
    "coop_actors/behaviours/",
    "coop_actors/loop.py",
    "coop_actors/trace/",
    "mcap/",
    "world_service/",
    "shapely/",
    "numpy/",
)
_SHELL = ("asyncio/", "uvloop/", "selectors.py", "protocol/transport/", "coop_actors/process.py")
_SHELL_WORLD = ("world_service/service.py", "world_service/driver.py", "world_service/members.py")
_RULES: list[tuple[str, tuple[str, ...]]] = [
    ("codec", ("protocol/codec.py", "msgspec/")),
    ("zenoh calls", ("zenoh/", "protocol/transport/bus.py")),
    ("hand-off and loop", _SHELL + _SHELL_WORLD),
    ("work", _WORK),
]
KINDS = [k for k, _ in _RULES] + ["bookkeeping"]  # the rest: logs, counters, phases, the trace's chunks


def kind_of(path: str) -> str:
    """The kind of work a source file does (a built-in is named `<built-in>:FUNCTION@CALLER'S FILE`)."""
    p = path.replace("\\", "/")
    if p.startswith("<built-in>:"):
        function, _, caller = p[len("<built-in>:") :].partition("@")
        if any(w in function for w in ("Publisher", "Session", "Subscriber", "Querier", "ZBytes")):
            return "zenoh calls"
        if "encode" in function or "decode" in function or "convert" in function:
            return "codec"
        p = caller
    for kind, parts in _RULES:
        if any(part in p for part in parts):
            return kind
    return "bookkeeping"


def _self_times(frame: Any, out: dict[str, float]) -> None:
    """Each frame's own time (its time less its children's), summed by file; built-ins by name and caller."""
    stack: list[tuple[Any, str]] = [(frame, "")]
    while stack:
        f, caller = stack.pop()
        path = f.file_path or caller or "?"
        key = path
        if path == "<built-in>" or f.is_synthetic:
            key = f"<built-in>:{f.function}@{caller}" if path == "<built-in>" else caller or "?"
        own = f.time - sum(c.time for c in f.children)
        out[key] = out.get(key, 0.0) + max(0.0, own)
        here = caller if path == "<built-in>" or f.is_synthetic else path
        stack.extend((c, here) for c in f.children)


def sampled(run: Callable[[], T], folder: str, suffix: str) -> T:
    """Run run() under the sampler; write its profile and CPU figures to folder (see the module docstring)."""
    try:
        from pyinstrument import Profiler
        from pyinstrument.stack_sampler import get_stack_sampler
    except ImportError:
        raise CoopError(f"{SAMPLE_NEEDS}: pip install 'pyinstrument>=5,<6' (it is in the test extra)") from None

    # The sampler's clock is this thread's CPU time, so a sample is CPU spent there: waits cost nothing.
    get_stack_sampler().timer_func = time.thread_time
    role = suffix.lstrip(".") or "world"
    prof = Profiler(interval=INTERVAL_S, async_mode="disabled")
    cpu0, main0, wall0 = time.process_time(), time.thread_time(), time.monotonic()
    prof.start()
    try:
        return run()
    finally:
        prof.stop()
        cpu, main, wall = time.process_time() - cpu0, time.thread_time() - main0, time.monotonic() - wall0
        d = Path(folder)
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{role}.txt").write_text(prof.output_text(unicode=False, color=False, show_all=False))
        by_file: dict[str, float] = {}
        root = prof.last_session.root_frame() if prof.last_session is not None else None
        if root is not None:
            _self_times(root, by_file)
        doc = {"role": role, "process_cpu_s": cpu, "main_cpu_s": main, "wall_s": wall, "by_file": by_file}
        (d / f"{role}.json").write_text(json.dumps(doc))


def split(doc: dict[str, Any]) -> dict[str, float]:
    """A process's CPU seconds by kind: work, codec, zenoh calls, hand-off and loop, bookkeeping, zenoh threads.

    The samples are of the main thread's CPU clock; they are scaled to the CPU it used (a sample's
    interval is not exact), and the event loop's own frames (uvloop runs the callbacks) are its loop.
    """
    sampled_s = {k: 0.0 for k in KINDS}
    for path, s in doc["by_file"].items():
        sampled_s[kind_of(path)] += s
    main, total = float(doc["main_cpu_s"]), sum(sampled_s.values())
    out = {k: v * main / total for k, v in sampled_s.items()} if total > 0 else dict.fromkeys(KINDS, 0.0)
    out["zenoh threads"] = max(0.0, float(doc["process_cpu_s"]) - main)
    return out

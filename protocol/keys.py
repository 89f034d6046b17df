"""Every key expression of the project, all under ``coop/<run_id>/``.

No other module builds a key string. Each creature publishes only under keys that
name it (``rf/<sender>/<kind>``, ``act/<creature>``), and the world sends each creature
its observation under a key that names it (``world/obs/<creature>``), so an access-control
rule can confine a creature to its own keys: what it says, and what it alone may hear.
"""

from __future__ import annotations

import re

from protocol.errors import KeySchemeError

__all__ = ["ANY_RUN_INFO", "Keys", "check_name", "check_run_id"]

_RUN_RE = re.compile(r"^[a-z0-9][a-z0-9-]{0,39}$")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,23}$")


ANY_RUN_INFO = "coop/*/ctl/run"
"""Where the run settings of whichever run a router serves are asked for (``coop join`` knows no run id yet)."""


def check_run_id(run_id: str) -> str:
    """Return run_id if it can stand in a key, else raise KeySchemeError."""
    if not _RUN_RE.match(run_id):
        raise KeySchemeError(f"run id {run_id!r} must match {_RUN_RE.pattern}")
    return run_id


def check_name(name: str) -> str:
    """Return name if it can stand in a key, else raise KeySchemeError."""
    if not _NAME_RE.match(name):
        raise KeySchemeError(f"name {name!r} must match {_NAME_RE.pattern}")
    return name


class Keys:
    """Key expressions of one run."""

    __slots__ = ("root", "run_id")

    def __init__(self, run_id: str) -> None:
        self.run_id = check_run_id(run_id)
        self.root = f"coop/{run_id}"

    # world -> creatures: the public tick all hear, and each creature's own observation
    @property
    def tick(self) -> str:
        return f"{self.root}/world/tick"

    def obs(self, creature: str) -> str:
        return f"{self.root}/world/obs/{check_name(creature)}"

    @property
    def obs_all(self) -> str:
        return f"{self.root}/world/obs/*"

    # creature -> world
    def act(self, creature: str) -> str:
        return f"{self.root}/act/{check_name(creature)}"

    @property
    def act_all(self) -> str:
        return f"{self.root}/act/*"

    # RF bus
    def rf(self, sender: str, kind: str) -> str:
        return f"{self.root}/rf/{check_name(sender)}/{kind}"

    @property
    def rf_all(self) -> str:
        return f"{self.root}/rf/**"

    def rf_to(self, receiver: str, sender: str, kind: str) -> str:
        """A copy addressed to one receiver in range (a radio with a range carries a message only that far)."""
        return f"{self.root}/rfto/{check_name(receiver)}/{check_name(sender)}/{kind}"

    def rf_to_me(self, receiver: str) -> str:
        return f"{self.root}/rfto/{check_name(receiver)}/**"

    # presence
    def alive(self, name: str) -> str:
        return f"{self.root}/alive/{check_name(name)}"

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/*"

    # operator and process control
    @property
    def cmd(self) -> str:
        return f"{self.root}/ctl/cmd"

    @property
    def proc(self) -> str:
        return f"{self.root}/ctl/proc"

    @property
    def run_info(self) -> str:
        return f"{self.root}/ctl/run"

    # trace
    def trace_faults(self, receiver: str) -> str:
        return f"{self.root}/trace/faults/{check_name(receiver)}"

    @property
    def trace_world(self) -> str:
        return f"{self.root}/trace/world"

    @property
    def trace_all(self) -> str:
        return f"{self.root}/trace/**"

    @property
    def everything(self) -> str:
        return f"{self.root}/**"

    def name_in(self, key: str) -> str:
        """The last chunk of a key (the creature a key names)."""
        return key.rsplit("/", 1)[-1]

    def sender_in_rf(self, key: str) -> str:
        """The sender chunk of an ``rf/<sender>/<kind>`` key."""
        parts = key.split("/")
        return parts[3] if len(parts) >= 5 else ""

    def sender_in_rf_to(self, key: str) -> str:
        """The sender chunk of an ``rfto/<receiver>/<sender>/<kind>`` key."""
        parts = key.split("/")
        return parts[4] if len(parts) >= 6 else ""

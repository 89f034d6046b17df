"""The operator's link (pure): commands to creatures wait for its next window, as the paper's controller's did."""

from __future__ import annotations

from protocol.messages import Command, MoveTo, Retrieve, Sleep, Wakeup
from protocol.scenario import OperatorLink

__all__ = ["CREATURE_COMMANDS", "Uplink", "command_tag"]

CREATURE_COMMANDS = (Retrieve, MoveTo, Sleep, Wakeup)  # what goes up the link; the rest acts on the world
CreatureCommand = Retrieve | MoveTo | Sleep | Wakeup


def command_tag(cmd: Command) -> str:
    """A command's wire tag (`retrieve`, `move_object`, ...)."""
    return str(type(cmd).__struct_config__.tag)


class Uplink:
    """Commands to creatures held until the tick the scenario's `operator` link delivers them."""

    def __init__(self, link: OperatorLink) -> None:
        self.link = link
        self.held: list[tuple[int, int, Command]] = []  # (due tick, order sent, command)
        self._sent = 0

    def route(self, t: int, due: list[Command]) -> tuple[list[Command], list[tuple[CreatureCommand, int]]]:
        """Of the commands sent at t: those that arrive now (held ones first, as sent), and those held, with when."""
        now = [c for d, _, c in self.held if d <= t]
        self.held = [h for h in self.held if h[0] > t]
        held: list[tuple[CreatureCommand, int]] = []
        for cmd in due:
            at = self.link.due(t)
            if isinstance(cmd, CREATURE_COMMANDS) and at > t:
                self.held.append((at, self._sent, cmd))
                self._sent += 1
                held.append((cmd, at))
            else:
                now.append(cmd)
        return now, held

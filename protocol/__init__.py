"""Wire protocol of the co-op: messages, key expressions, codecs, fault decisions, scenarios. No I/O."""

from protocol.codec import (
    MAX_PAYLOAD,
    TopicCodec,
    act_codec,
    cmd_codec,
    encode,
    obs_codec,
    proc_codec,
    rf_codec,
    tick_codec,
    trace_codec,
)
from protocol.errors import BusError, CoopError, DecodeError, KeySchemeError, ScenarioError, StoppedError
from protocol.faults import Decision, FaultPlan, Kill, LinkFaults, Partition, decide
from protocol.keys import Keys, check_name, check_run_id
from protocol.scenario import (
    Budget,
    CreatureSpec,
    ObjectSpec,
    Scenario,
    ScheduledCommand,
    load_scenario,
    parse_scenario,
)

__all__ = [
    "MAX_PAYLOAD",
    "Budget",
    "BusError",
    "CoopError",
    "CreatureSpec",
    "Decision",
    "DecodeError",
    "FaultPlan",
    "KeySchemeError",
    "Keys",
    "Kill",
    "LinkFaults",
    "ObjectSpec",
    "Partition",
    "Scenario",
    "ScenarioError",
    "ScheduledCommand",
    "StoppedError",
    "TopicCodec",
    "act_codec",
    "check_name",
    "check_run_id",
    "cmd_codec",
    "decide",
    "encode",
    "load_scenario",
    "obs_codec",
    "parse_scenario",
    "proc_codec",
    "rf_codec",
    "tick_codec",
    "trace_codec",
]

"""The router's policy of a secure run: default deny, and every creature confined to keys that name it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import zenoh

from protocol.acl import MESSAGES, access_control, format_policy
from protocol.keys import ANY_RUN_INFO, Keys

K = Keys("run-1")


def _allowed(policy: dict[str, Any], role: str, flow: str, message: str) -> set[str]:
    """Every key expression the policy allows role, for one message kind in one flow."""
    rules = {r["id"]: r for r in policy["rules"]}
    (mine,) = [p for p in policy["policies"] if p["subjects"] == [role]]
    return {
        k
        for rid in mine["rules"]
        for k in rules[rid]["key_exprs"]
        if flow in rules[rid]["flows"] and message in rules[rid]["messages"]
    }


def test_the_policy_denies_by_default_and_zenoh_accepts_it() -> None:
    policy = access_control("run-1", ["r1", "r2"])
    assert policy["enabled"] is True and policy["default_permission"] == "deny"
    conf = zenoh.Config()
    conf.insert_json5("access_control", json.dumps(policy))  # raises on a field or message Zenoh does not know
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"


def test_a_creature_puts_only_on_keys_that_name_it() -> None:
    policy = access_control("run-1", ["r1", "r2"])
    own = {K.act("r2"), f"{K.root}/rf/r2/**", f"{K.root}/rfto/*/r2/**", K.trace_faults("r2")}
    assert _allowed(policy, "r2", "ingress", "put") == own  # with a radio range, copies to those in range
    assert _allowed(policy, "r2", "ingress", "liveliness_token") == {K.alive("r2")}


def test_a_creature_hears_the_tick_its_own_observation_and_the_radio_only() -> None:
    policy = access_control("run-1", ["r1", "r2"])
    heard = {K.tick, K.obs("r2"), K.rf_all, K.rf_to_me("r2")}
    assert _allowed(policy, "r2", "ingress", "declare_subscriber") == heard
    assert _allowed(policy, "r2", "egress", "put") == heard


def test_only_the_operator_asks_the_world_for_commands() -> None:
    policy = access_control("run-1", ["r1"])
    roles = ("world", "operator", "recorder", "r1")
    askers = {role for role in roles if K.cmd in _allowed(policy, role, "ingress", "query")}
    assert askers == {"operator"}
    assert ANY_RUN_INFO in _allowed(policy, "r1", "ingress", "query")  # `coop join` asks for the run's settings


def test_the_recorder_says_nothing() -> None:
    policy = access_control("run-1", ["r1"])
    for message in MESSAGES:
        assert not _allowed(policy, "recorder", "ingress", message) - (
            {f"{K.root}/**"} if message == "declare_subscriber" else set()
        ), message


def test_every_role_of_the_run_has_a_subject_matched_on_its_common_name() -> None:
    policy = access_control("run-1", ["b1", "r1"])
    assert {s["id"]: s["cert_common_names"] for s in policy["subjects"]} == {
        r: [r] for r in ("world", "recorder", "operator", "b1", "r1")
    }


def test_the_deploy_folders_example_is_the_policy_the_router_of_that_run_enforces() -> None:
    example = Path(__file__).parents[2] / "deploy" / "secure" / "paper-policy.json"
    policy = access_control("paper-1-000000", ["b1", "b2", "r1", "r2", "r3"])
    assert example.read_text() == format_policy(policy)
    assert json.loads(example.read_text())["access_control"] == policy

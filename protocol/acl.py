"""The router's access-control policy of a secure run, generated from the run's id and creature names.

Zenoh's ``access_control`` filters every message the router receives from a session (``ingress``)
or sends to one (``egress``), matched on the session's certificate common name; what no rule
allows is denied. The policy follows the key layout of ``protocol.keys``:

- a creature may put only on its own keys (``act/<name>``, ``rf/<name>/**``, ``trace/faults/<name>``),
  hold only its own liveliness token, and hear only the tick, its own observation and the radio;
- the world puts the tick, the observations, its frames and process requests, hears every act and
  every liveliness token, and answers operator commands and the run's settings;
- the operator asks the world (``ctl/cmd``), carries out process faults (``ctl/proc``) and, for its
  console, watches the world's frames, the fault decisions and the observations;
- the recorder hears everything and says nothing.

Declarations of subscribers and queryables travel to every role: a publisher's session sends a
put only where the router declared a matching subscriber, so denying them would silence the
allowed traffic too. A declaration says that someone listens on a key, never what was said there.
"""

from __future__ import annotations

import json
from typing import Any

from protocol.keys import ANY_RUN_INFO, Keys, check_name

__all__ = ["MESSAGES", "ROLES", "access_control", "format_policy", "rules_of"]

ROLES = ("router", "world", "recorder", "operator")
"""The roles every secure run has, besides one per creature."""

MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
"""Every message kind Zenoh's access control filters."""

# (flow, messages, keys): the keys are relative to the run's root, "*" standing for any creature;
# ANY_RUN_INFO is absolute, since `coop join` asks for the settings before it knows the run's id.
_Grant = tuple[str, tuple[str, ...], tuple[str, ...]]

_PUT = ("put", "delete")


def _creature(name: str) -> list[_Grant]:
    own = (f"act/{name}", f"rf/{name}/**", f"rfto/*/{name}/**", f"trace/faults/{name}")
    heard = ("world/tick", f"world/obs/{name}", "rf/**", f"rfto/{name}/**")
    return [
        ("ingress", _PUT, own),
        ("ingress", ("liveliness_token",), (f"alive/{name}",)),
        ("ingress", ("declare_subscriber",), heard),
        ("egress", ("put",), heard),
        # A remote creature asks the live run for its settings (`coop join`).
        ("ingress", ("query",), (ANY_RUN_INFO,)),
        ("egress", ("reply",), ("ctl/run",)),
    ]


_WORLD: list[_Grant] = [
    ("ingress", _PUT, ("world/tick", "world/obs/*", "trace/world", "ctl/proc")),
    ("ingress", ("declare_subscriber",), ("act/*", "ctl/proc")),
    ("egress", ("put",), ("act/*", "ctl/proc")),
    ("ingress", ("liveliness_token",), ("alive/world",)),
    ("ingress", ("declare_liveliness_subscriber", "liveliness_query"), ("alive/*",)),
    ("egress", ("liveliness_token", "reply"), ("alive/*",)),
    ("ingress", ("declare_queryable", "reply"), ("ctl/cmd", "ctl/run")),
    ("egress", ("query",), ("ctl/cmd", ANY_RUN_INFO)),
]

_OPERATOR: list[_Grant] = [
    ("ingress", ("query",), ("ctl/cmd", ANY_RUN_INFO)),
    ("egress", ("reply",), ("ctl/cmd", "ctl/run")),
    ("ingress", (*_PUT, "declare_subscriber"), ("ctl/proc",)),
    ("egress", ("put",), ("ctl/proc",)),
    # The operator's console (`coop view`) watches the world's frames, the fault decisions and whichever
    # creature's observation its page has selected; it hears no act and no radio.
    ("ingress", ("declare_subscriber",), ("trace/**", "world/obs/*")),
    ("egress", ("put",), ("trace/**", "world/obs/*")),
]

_RECORDER: list[_Grant] = [
    ("ingress", ("declare_subscriber",), ("**",)),
    ("egress", ("put",), ("**",)),
]

# Every role learns where subscribers and queryables are, so that its allowed puts and queries are routed.
_ROUTING: list[_Grant] = [("egress", ("declare_subscriber", "declare_queryable"), ("**",))]


def rules_of(role: str) -> list[_Grant]:
    """What a role may do, beyond learning where others listen: (flow, messages, keys under the run)."""
    fixed = {"world": _WORLD, "operator": _OPERATOR, "recorder": _RECORDER, "router": []}
    if role in fixed:
        return fixed[role]
    return _creature(check_name(role))


def access_control(run_id: str, creatures: list[str]) -> dict[str, Any]:
    """The ``access_control`` section of the run's router config: default deny, one policy per role."""
    root = Keys(run_id).root
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for role in [*ROLES, *creatures]:
        if role == "router":
            continue
        ids = []
        for i, (flow, messages, keys) in enumerate([*rules_of(role), *_ROUTING]):
            rule_id = f"{role}-{i}"
            ids.append(rule_id)
            rules.append(
                {
                    "id": rule_id,
                    "permission": "allow",
                    "flows": [flow],
                    "messages": list(messages),
                    "key_exprs": [k if k == ANY_RUN_INFO else f"{root}/{k}" for k in keys],
                }
            )
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"rules": ids, "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def format_policy(policy: dict[str, Any]) -> str:
    """A policy as a router config file's ``access_control`` section, one rule, subject or policy a line."""
    lines = ["{", '  "access_control": {']
    lines += [f"    {json.dumps(k)}: {json.dumps(policy[k])}," for k in ("enabled", "default_permission")]
    for i, k in enumerate(("rules", "subjects", "policies")):
        lines.append(f"    {json.dumps(k)}: [")
        lines += [f"      {json.dumps(item)}," for item in policy[k]]
        lines[-1] = lines[-1].rstrip(",")
        lines.append("    ]," if i < 2 else "    ]")
    return "\n".join([*lines, "  }", "}"]) + "\n"

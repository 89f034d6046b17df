"""``coop keys``: a certificate authority for one run and a certificate per role, with each role's Zenoh TLS config.

The roles are the router, the world, the recorder, the operator and each creature of the scenario (its
name is its certificate's common name, which the router's access control matches). Every key is an EC
P-256 key written with mode 0600; every certificate is signed by the run's authority and names the hosts
the router may be dialled at. Next to each pair, ``<role>.json5`` is the Zenoh config that session opens
with: mutual TLS against the run's authority, and for the router the listening side.
"""

from __future__ import annotations

import argparse
import datetime
import ipaddress
import json
import os
from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from coop_actors.exits import EXIT_OK

__all__ = ["KEYS_COMMANDS", "ROLES", "add_keys_parser", "make_keys", "roles_of"]

ROLES = ("router", "world", "recorder", "operator")
"""The roles every run has, besides one per creature."""

DAYS = 30


def roles_of(creatures: list[str]) -> list[str]:
    """Every role of a run with these creatures, the fixed ones first."""
    clash = sorted(set(creatures) & set(ROLES))
    if clash:
        raise ValueError(f"creature name {clash[0]!r} is a role's name; rename the creature")
    return [*ROLES, *creatures]


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, 0o600)  # an existing file keeps its mode through O_CREAT: set it


def _sans(hosts: list[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def _tls_config(out: Path, role: str) -> dict[str, Any]:
    tls: dict[str, Any] = {"root_ca_certificate": str(out / "ca.pem"), "enable_mtls": True}
    if role == "router":
        tls |= {"listen_private_key": str(out / "router.key"), "listen_certificate": str(out / "router.pem")}
    else:
        tls |= {"connect_private_key": str(out / f"{role}.key"), "connect_certificate": str(out / f"{role}.pem")}
    return {"transport": {"link": {"tls": tls}}}


def make_keys(out: Path, creatures: list[str], hosts: list[str], days: int = DAYS, run: str = "") -> list[str]:
    """Write the run's authority and every role's key, certificate and Zenoh config into out; the roles."""
    roles = roles_of(creatures)
    out.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name(f"coop run authority {run}".strip())
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(out / "ca.key", ca_key)
    (out / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    for role in roles:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (
            x509.CertificateBuilder()
            .subject_name(_name(role))
            .issuer_name(ca_name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_sans(hosts), critical=False)
            .add_extension(
                x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                critical=False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        _write_key(out / f"{role}.key", key)
        (out / f"{role}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        (out / f"{role}.json5").write_text(json.dumps(_tls_config(out.resolve(), role), indent=2) + "\n")
    return roles


def add_keys_parser(sub: Any) -> None:
    """The ``keys`` sub-command."""
    p = sub.add_parser("keys", help="a certificate authority and a certificate per role, for a secure run")
    p.add_argument("scenario", help="built-in name or path to a TOML file: its creatures get one each")
    p.add_argument("--out", required=True, metavar="DIR", help="where to write the keys, certificates and configs")
    p.add_argument(
        "--host",
        action="append",
        default=None,
        help="a name or address the router is dialled at (repeatable; default localhost and 127.0.0.1)",
    )
    p.add_argument("--days", type=int, default=DAYS, help=f"how long the certificates are valid (default {DAYS})")


def _cmd_keys(args: argparse.Namespace) -> int:
    from coop_actors.scenarios import resolve_scenario
    from protocol.errors import ScenarioError

    sc = resolve_scenario(args.scenario)
    if args.days < 1:
        raise ScenarioError(f"--days: {args.days} must be >= 1")
    try:
        roles = make_keys(
            Path(args.out), [c.name for c in sc.creatures], args.host or ["localhost", "127.0.0.1"], args.days, sc.name
        )
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    print(f"{len(roles)} roles ({', '.join(roles)}): keys, certificates and Zenoh configs in {args.out}")
    return EXIT_OK


KEYS_COMMANDS = {"keys": _cmd_keys}

"""`coop keys`: a run's authority, one certificate per role named by its common name, private keys kept private."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from coop_actors.keys import ROLES, make_keys, roles_of


def _cn(cert: x509.Certificate) -> str:
    return str(cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value)


def test_every_role_gets_a_certificate_signed_by_the_runs_authority_with_its_name_as_common_name(
    tmp_path: Path,
) -> None:
    roles = make_keys(tmp_path, ["b1", "r1"], ["localhost", "127.0.0.1"], run="paper")
    assert roles == [*ROLES, "b1", "r1"]
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    public = ca.public_key()
    assert isinstance(public, ec.EllipticCurvePublicKey)
    for role in roles:
        cert = x509.load_pem_x509_certificate((tmp_path / f"{role}.pem").read_bytes())
        assert _cn(cert) == role and cert.issuer == ca.subject
        cert.verify_directly_issued_by(ca)  # raises if the authority did not sign it
        sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert sans.get_values_for_type(x509.DNSName) == ["localhost"]


def test_private_keys_are_written_readable_by_their_owner_only(tmp_path: Path) -> None:
    (tmp_path / "r1.key").write_text("old")
    (tmp_path / "r1.key").chmod(0o644)
    make_keys(tmp_path, ["r1"], ["localhost"])
    for key in tmp_path.glob("*.key"):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key.name


def test_each_roles_zenoh_config_points_at_its_own_pair_and_the_router_listens_with_mutual_tls(tmp_path: Path) -> None:
    make_keys(tmp_path, ["r1"], ["localhost"])
    r1 = json.loads((tmp_path / "r1.json5").read_text())["transport"]["link"]["tls"]
    router = json.loads((tmp_path / "router.json5").read_text())["transport"]["link"]["tls"]
    assert r1["connect_certificate"].endswith("/r1.pem") and r1["enable_mtls"] is True
    assert router["listen_private_key"].endswith("/router.key") and router["enable_mtls"] is True
    assert r1["root_ca_certificate"] == router["root_ca_certificate"]


def test_a_creature_named_like_a_role_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="'world'"):
        roles_of(["r1", "world"])

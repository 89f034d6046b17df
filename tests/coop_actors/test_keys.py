"""`coop keys`: a run's authority, one certificate per role named by its common name, private keys kept private."""

from __future__ import annotations

import json
import re
import stat
from pathlib import Path
from typing import Any

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from coop_actors.keys import ROLES, check_folder, make_keys, roles_of
from protocol.errors import KeyFileError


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


def test_a_folder_made_by_coop_keys_passes_the_check(tmp_path: Path) -> None:
    check_folder(tmp_path, make_keys(tmp_path, ["r1"], ["localhost"]))


@pytest.mark.parametrize(
    ("spoil", "message"),
    [
        (lambda d: (d / "r1.key").unlink(), "r1.key: no such file"),
        (lambda d: (d / "r1.key").chmod(0o640), "r1.key: mode 0640 lets others read the key"),
        (lambda d: (d / "r1.key").write_text("not a key"), "r1.key: not an unencrypted PEM private key"),
        (lambda d: (d / "r1.pem").write_text("junk"), "r1.pem: not a PEM certificate"),
        (lambda d: (d / "r1.pem").write_bytes((d / "operator.pem").read_bytes()), "common name ['operator']"),
        (lambda d: (d / "r1.key").write_bytes((d / "world.key").read_bytes()), "r1.pem: certifies another key"),
        (lambda d: (d / "r1.json5").unlink(), "r1.json5: no such file"),
    ],
)
def test_a_bad_missing_or_unsafe_file_is_named_in_the_error(tmp_path: Path, spoil: Any, message: str) -> None:
    roles = make_keys(tmp_path, ["r1"], ["localhost"])
    spoil(tmp_path)
    with pytest.raises(KeyFileError, match=re.escape(message)):
        check_folder(tmp_path, roles)


def test_a_certificate_from_another_authority_is_refused(tmp_path: Path) -> None:
    roles = make_keys(tmp_path / "a", ["r1"], ["localhost"])
    make_keys(tmp_path / "b", ["r1"], ["localhost"])
    for suffix in (".key", ".pem"):
        (tmp_path / "a" / f"r1{suffix}").write_bytes((tmp_path / "b" / f"r1{suffix}").read_bytes())
    with pytest.raises(KeyFileError, match=r"r1\.pem: not issued by"):
        check_folder(tmp_path / "a", roles)

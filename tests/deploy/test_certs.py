"""``rehab certs``: the CA, node certificates, the common-name convention, key modes."""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from cryptography.x509.verification import PolicyBuilder, Store, VerificationError

from backend.cli import main as rehab
from backend.deploy import certs


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _load(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _cn(cert: x509.Certificate) -> str:
    return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


@pytest.fixture
def ca_dir(tmp_path):
    d = tmp_path / "ca"
    assert rehab(["certs", "init", "--dir", str(d)]) == 0
    return d


@pytest.fixture
def permissive_umask():
    # The key's mode must not depend on the caller's umask.
    old = os.umask(0)
    yield
    os.umask(old)


@pytest.mark.parametrize(
    "role, site, name, cn",
    [("device", "a", "rig-1", "device:a:rig-1"), ("backend", "clinic-a", "backend-1", "backend:clinic-a:backend-1"),
     ("monitor", "b", "alice", "monitor:b:alice"), ("router", "a", "router", "router:a:router")],
)
def test_common_name_convention_round_trips(role, site, name, cn):
    assert certs.common_name(role, site, name) == cn
    assert certs.parse_common_name(cn) == (role, site, name)


@pytest.mark.parametrize(
    "role, site, name",
    [("admin", "a", "x"), ("device", "a:b", "rig-1"), ("device", "a", "rig/1"), ("device", "", "rig-1"), ("device", "a", "*")],
)
def test_common_name_refuses_what_would_be_ambiguous_or_unknown(role, site, name):
    with pytest.raises(ValueError):
        certs.common_name(role, site, name)


@pytest.mark.parametrize("cn", ["device-a-rig-1", "device:a", "device:a:rig-1:x", "boss:a:x", "device:a:"])
def test_parse_common_name_refuses_others(cn):
    with pytest.raises(ValueError):
        certs.parse_common_name(cn)


def test_init_writes_a_ca_with_a_private_key(tmp_path, permissive_umask):
    d = tmp_path / "ca"
    assert rehab(["certs", "init", "--dir", str(d)]) == 0
    assert _mode(d / "ca.key") == 0o600
    assert _mode(d / "ca.crt") == 0o644
    assert _mode(d) == 0o700
    ca = _load(d / "ca.crt")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    ca.verify_directly_issued_by(ca)  # self-signed
    key = serialization.load_pem_private_key((d / "ca.key").read_bytes(), password=None)
    assert key.public_key() == ca.public_key()


def test_init_refuses_to_replace_a_ca(ca_dir, capsys):
    before = (ca_dir / "ca.key").read_bytes()
    assert rehab(["certs", "init", "--dir", str(ca_dir)]) == 1
    assert "exists" in capsys.readouterr().err
    assert (ca_dir / "ca.key").read_bytes() == before


@pytest.mark.parametrize("role", ["device", "backend", "monitor"])
def test_issue_writes_a_pair_signed_by_the_ca(ca_dir, role, capsys, permissive_umask):
    assert rehab(["certs", "issue", "--dir", str(ca_dir), "--role", role, "--name", "n-1", "--site", "a"]) == 0
    assert f"{role}:a:n-1" in capsys.readouterr().out
    crt, key_path = ca_dir / "n-1.crt", ca_dir / "n-1.key"
    assert _mode(key_path) == 0o600
    cert, ca = _load(crt), _load(ca_dir / "ca.crt")
    assert _cn(cert) == f"{role}:a:n-1"
    assert cert.issuer == ca.subject
    cert.verify_directly_issued_by(ca)  # raises if the signature is not the CA's
    key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    assert key.public_key() == cert.public_key()
    assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(eku) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
    assert cert.not_valid_after_utc <= ca.not_valid_after_utc


def test_issued_certificate_verifies_for_loopback_tls_both_ways(ca_dir):
    certs.issue(ca_dir, role="router", name="router", site="a", hosts=["router.site-a.example", "10.0.0.7"])
    cert, ca = _load(ca_dir / "router.crt"), _load(ca_dir / "ca.crt")
    store = Store([ca])
    now = dt.datetime.now(dt.timezone.utc)
    # What a TLS client checks of the router, by each name it may dial...
    for name in (x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
                 x509.DNSName("router.site-a.example"), x509.IPAddress(ipaddress.ip_address("10.0.0.7"))):
        chain = PolicyBuilder().store(store).time(now).build_server_verifier(name).verify(cert, [])
        assert chain[-1] == ca
    # ...and what the router checks of a client under mutual TLS.
    verified = PolicyBuilder().store(store).time(now).build_client_verifier().verify(cert, [])
    assert verified.chain[-1] == ca
    with pytest.raises(VerificationError):
        PolicyBuilder().store(store).time(now).build_server_verifier(x509.DNSName("elsewhere.example")).verify(cert, [])


def test_certificate_of_another_ca_does_not_verify(tmp_path):
    certs.init_ca(tmp_path / "one")
    certs.init_ca(tmp_path / "two")
    certs.issue(tmp_path / "two", role="device", name="rig-1", site="a")
    store = Store([_load(tmp_path / "one" / "ca.crt")])
    with pytest.raises(VerificationError):
        PolicyBuilder().store(store).build_client_verifier().verify(_load(tmp_path / "two" / "rig-1.crt"), [])


def test_issue_refuses_to_overwrite_and_force_keeps_the_key_private(ca_dir, permissive_umask):
    certs.issue(ca_dir, role="device", name="rig-1", site="a")
    os.chmod(ca_dir / "rig-1.key", 0o644)  # someone loosened it
    before = (ca_dir / "rig-1.crt").read_bytes()
    assert rehab(["certs", "issue", "--dir", str(ca_dir), "--role", "device", "--name", "rig-1", "--site", "a"]) == 1
    assert (ca_dir / "rig-1.crt").read_bytes() == before
    assert rehab(["certs", "issue", "--dir", str(ca_dir), "--role", "device", "--name", "rig-1", "--site", "a", "--force"]) == 0
    assert (ca_dir / "rig-1.crt").read_bytes() != before
    assert _mode(ca_dir / "rig-1.key") == 0o600


def test_issue_out_keeps_two_sites_devices_of_one_name_apart(ca_dir):
    for site in ("a", "b"):
        certs.issue(ca_dir, role="device", name="rig-1", site=site, out=ca_dir.parent / site)
    assert _cn(_load(ca_dir.parent / "a" / "rig-1.crt")) == "device:a:rig-1"
    assert _cn(_load(ca_dir.parent / "b" / "rig-1.crt")) == "device:b:rig-1"


def test_issue_without_a_ca_or_with_a_bad_name_fails_cleanly(tmp_path, capsys):
    assert rehab(["certs", "issue", "--dir", str(tmp_path), "--role", "device", "--name", "rig-1", "--site", "a"]) == 2
    assert "rehab certs init" in capsys.readouterr().err
    certs.init_ca(tmp_path)
    assert rehab(["certs", "issue", "--dir", str(tmp_path), "--role", "device", "--name", "a:b", "--site", "a"]) == 2
    assert not list(tmp_path.glob("a:b*"))
    with pytest.raises(SystemExit):
        rehab(["certs", "issue", "--dir", str(tmp_path), "--role", "admin", "--name", "x", "--site", "a"])

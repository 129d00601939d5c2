"""Certificates for the Zenoh router mesh: one CA per deployment, one key pair per node.

``rehab certs init --dir D``
    writes the CA: ``D/ca.crt`` and ``D/ca.key`` (mode 0600).
``rehab certs issue --dir D --role ROLE --name N --site S [--out O] [--host H ...]``
    writes ``O/N.crt`` and ``O/N.key`` (mode 0600), signed by the CA in ``D``
    (``O`` defaults to ``D``).  Two nodes of one name at two sites (``rig-1``
    at ``a`` and at ``b``) go to two ``--out`` directories.

Common-name convention
----------------------
The subject common name (CN) is ``<role>:<site>:<name>``, e.g. ``device:a:rig-1``,
``backend:a:backend-1``, ``monitor:b:alice``, ``router:a:router``.  The routers'
access control (:mod:`backend.deploy.acl`) keys its rules on it, so the CN *is*
the node's identity: a device's CN names the device id whose keys it may use.
``site`` and ``name`` are ids of the key space (:func:`hardware.protocol.keys.validate_name`),
which never contain ``:``, so a CN splits back into one triple only
(``device-a-b-c`` would not: site ``a-b`` or device ``b-c``?).

Roles: ``device`` (a device node), ``backend`` (a backend node and its session
workers), ``monitor`` (a read-only raw Zenoh client), ``router`` (a router's own
listening and meshing certificate).

Every certificate is good for both TLS server and client authentication (a router
listens and dials its peers with one certificate) and names ``localhost`` and
``127.0.0.1`` as subject alternative names, so loopback TLS verifies; ``--host``
adds a machine's DNS names or addresses.  Keys are ECDSA P-256, in unencrypted
PKCS#8 PEM as Zenoh reads them: protect them with the file mode.
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from hardware.protocol.keys import validate_name

__all__ = [
    "ROLES",
    "CertificateExists",
    "IssuedFiles",
    "add_arguments",
    "common_name",
    "init_ca",
    "issue",
    "load_ca",
    "main",
    "make_ca",
    "make_certificate",
    "parse_common_name",
    "run",
]

ROLES = ("device", "backend", "monitor", "router")

CA_CERT_FILE = "ca.crt"
CA_KEY_FILE = "ca.key"
#: Names every certificate carries, so a router on loopback verifies.
LOOPBACK_HOSTS = ("localhost", "127.0.0.1")

_SEPARATOR = ":"
# A little slack for clocks that disagree by a few minutes.
_BACKDATE = dt.timedelta(minutes=5)


class CertificateExists(FileExistsError):
    """The file to write is there already (pass ``overwrite=True`` / ``--force``)."""


@dataclass(frozen=True)
class IssuedFiles:
    """Where a certificate and its key were written."""

    certificate: Path
    key: Path


def common_name(role: str, site: str, name: str) -> str:
    """The certificate common name of a node: ``<role>:<site>:<name>``.

    Parameters
    ----------
    role : {"device", "backend", "monitor", "router"}
    site : str
        Site id, as in the key space (``rehab/<site>/...``).
    name : str
        Node name; for a device, its device id.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If the role is unknown or the site or name is not a valid id.

    Examples
    --------
    >>> common_name("device", "a", "rig-1")
    'device:a:rig-1'
    """
    if role not in ROLES:
        raise ValueError(f"unknown role {role!r}: use one of {', '.join(ROLES)}")
    return _SEPARATOR.join((role, validate_name(site), validate_name(name)))


def parse_common_name(cn: str) -> tuple[str, str, str]:
    """Split a common name made by :func:`common_name` into ``(role, site, name)``.

    Raises
    ------
    ValueError
        If ``cn`` does not follow the convention.

    Examples
    --------
    >>> parse_common_name("monitor:b:alice")
    ('monitor', 'b', 'alice')
    """
    parts = cn.split(_SEPARATOR)
    if len(parts) != 3:
        raise ValueError(f"not a rehab common name (<role>:<site>:<name>): {cn!r}")
    if common_name(*parts) != cn:  # validates each part
        raise ValueError(f"not a rehab common name: {cn!r}")
    return parts[0], parts[1], parts[2]


def _now() -> dt.datetime:
    return dt.datetime.now(dt.timezone.utc)


def make_ca(
    *, name: str = "rehab console CA", days: int = 3650, now: dt.datetime | None = None
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """A new self-signed CA certificate and its key (nothing is written).

    Parameters
    ----------
    name : str
        The CA's common name.
    days : int
        Validity from ``now``.
    now : datetime, optional
        Start of validity (UTC); defaults to the current time.

    Returns
    -------
    certificate : cryptography.x509.Certificate
    key : cryptography.hazmat.primitives.asymmetric.ec.EllipticCurvePrivateKey

    Examples
    --------
    >>> cert, key = make_ca(name="test CA", days=1)
    >>> cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    True
    """
    now = now or _now()
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    ski = x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - _BACKDATE)
        .not_valid_after(now + dt.timedelta(days=days))
        # path_length 0: this CA signs node certificates, never another CA.
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
                          key_encipherment=False, data_encipherment=False, key_agreement=False,
                          encipher_only=False, decipher_only=False),
            critical=True,
        )
        .add_extension(ski, critical=False)
        .sign(key, hashes.SHA256())
    )
    return cert, key


def _san(hosts: tuple[str, ...] | list[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in dict.fromkeys((*LOOPBACK_HOSTS, *hosts)):  # keeps order, drops repeats
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def make_certificate(
    ca_certificate: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    *,
    role: str,
    site: str,
    name: str,
    hosts: tuple[str, ...] | list[str] = (),
    days: int = 397,
    now: dt.datetime | None = None,
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """A node certificate signed by the CA, and its new key (nothing is written).

    Parameters
    ----------
    ca_certificate, ca_key
        The CA (see :func:`make_ca`).
    role, site, name : str
        Make the common name (:func:`common_name`).
    hosts : sequence of str
        DNS names or IP addresses to add to ``localhost`` and ``127.0.0.1`` as
        subject alternative names (a router's address on the clinic network).
    days : int
        Validity from ``now`` (397 days: what browsers accept, a yearly renewal).
    now : datetime, optional
        Start of validity (UTC); defaults to the current time.

    Returns
    -------
    certificate : cryptography.x509.Certificate
    key : cryptography.hazmat.primitives.asymmetric.ec.EllipticCurvePrivateKey

    Raises
    ------
    ValueError
        If the common name's parts are invalid.

    Examples
    --------
    >>> ca, ca_key = make_ca(days=1)
    >>> cert, _ = make_certificate(ca, ca_key, role="device", site="a", name="rig-1", days=1)
    >>> cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    'device:a:rig-1'
    """
    cn = common_name(role, site, name)
    now = now or _now()
    key = ec.generate_private_key(ec.SECP256R1())
    ca_ski = ca_certificate.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)]))
        .issuer_name(ca_certificate.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - _BACKDATE)
        .not_valid_after(min(now + dt.timedelta(days=days), ca_certificate.not_valid_after_utc))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False, content_commitment=False,
                          key_encipherment=False, data_encipherment=False, key_agreement=False,
                          encipher_only=False, decipher_only=False),
            critical=True,
        )
        # Both: a router listens (server) and dials its mesh peers (client) with one certificate.
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        .add_extension(_san(tuple(hosts)), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return cert, key


def _write(path: Path, data: bytes, *, mode: int, overwrite: bool) -> None:
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    try:
        fd = os.open(path, flags, mode)
    except FileExistsError:
        raise CertificateExists(f"{path} exists (use --force to replace it)") from None
    with os.fdopen(fd, "wb") as fh:
        # An existing file keeps its old mode through O_TRUNC: set it.
        os.fchmod(fh.fileno(), mode)
        fh.write(data)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())


def _write_pair(cert: x509.Certificate, key: ec.EllipticCurvePrivateKey, cert_path: Path, key_path: Path, *, overwrite: bool) -> IssuedFiles:
    if not overwrite:
        for path in (cert_path, key_path):
            if path.exists():
                raise CertificateExists(f"{path} exists (use --force to replace it)")
    # The key first: a certificate without its key is of no use to anyone.
    _write(key_path, _key_pem(key), mode=0o600, overwrite=overwrite)
    _write(cert_path, cert.public_bytes(serialization.Encoding.PEM), mode=0o644, overwrite=overwrite)
    return IssuedFiles(certificate=cert_path, key=key_path)


def init_ca(directory: str | os.PathLike, *, name: str = "rehab console CA", days: int = 3650, overwrite: bool = False) -> IssuedFiles:
    """Make a CA and write ``ca.crt`` and ``ca.key`` (mode 0600) into ``directory``.

    Parameters
    ----------
    directory : path
        Created (mode 0700) if missing.
    name : str
        The CA's common name.
    days : int
        Validity.
    overwrite : bool
        Replace an existing CA; every certificate it signed stops verifying.

    Returns
    -------
    IssuedFiles

    Raises
    ------
    CertificateExists
        If ``directory`` has a CA already and ``overwrite`` is false.
    """
    directory = Path(directory)
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    cert, key = make_ca(name=name, days=days)
    return _write_pair(cert, key, directory / CA_CERT_FILE, directory / CA_KEY_FILE, overwrite=overwrite)


def load_ca(directory: str | os.PathLike) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """Read the CA certificate and key that :func:`init_ca` wrote into ``directory``."""
    directory = Path(directory)
    cert = x509.load_pem_x509_certificate((directory / CA_CERT_FILE).read_bytes())
    key = serialization.load_pem_private_key((directory / CA_KEY_FILE).read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise ValueError(f"{directory / CA_KEY_FILE}: not an EC key")
    return cert, key


def issue(
    directory: str | os.PathLike,
    *,
    role: str,
    name: str,
    site: str,
    out: str | os.PathLike | None = None,
    hosts: tuple[str, ...] | list[str] = (),
    days: int = 397,
    overwrite: bool = False,
) -> IssuedFiles:
    """Issue a node certificate with the CA of ``directory``: ``<out>/<name>.crt`` and ``.key``.

    Parameters
    ----------
    directory : path
        Holds ``ca.crt`` and ``ca.key``.
    role, name, site : str
        See :func:`common_name`.
    out : path, optional
        Where to write (default ``directory``); created (mode 0700) if missing.
    hosts : sequence of str
        Extra subject alternative names (:func:`make_certificate`).
    days : int
        Validity, at most the CA's.
    overwrite : bool
        Replace existing files of that name.

    Returns
    -------
    IssuedFiles

    Raises
    ------
    CertificateExists
        If the files exist and ``overwrite`` is false.
    FileNotFoundError
        If ``directory`` has no CA.
    ValueError
        If the role, site or name is invalid.
    """
    common_name(role, site, name)  # fail before touching the CA
    ca_cert, ca_key = load_ca(directory)
    out_dir = Path(out) if out is not None else Path(directory)
    out_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
    cert, key = make_certificate(ca_cert, ca_key, role=role, site=site, name=name, hosts=hosts, days=days)
    return _write_pair(cert, key, out_dir / f"{name}.crt", out_dir / f"{name}.key", overwrite=overwrite)


# -- CLI ------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``init`` and ``issue`` to the ``rehab certs`` parser."""
    sub = parser.add_subparsers(dest="certs_command", required=True)
    init = sub.add_parser("init", help="make a CA: DIR/ca.crt and DIR/ca.key")
    init.add_argument("--dir", required=True, type=Path)
    init.add_argument("--days", type=int, default=3650)
    init.add_argument("--force", action="store_true", help="replace an existing CA")
    iss = sub.add_parser("issue", help="issue OUT/NAME.crt and OUT/NAME.key signed by DIR's CA")
    iss.add_argument("--dir", required=True, type=Path, help="directory with ca.crt and ca.key")
    iss.add_argument("--role", required=True, choices=ROLES)
    iss.add_argument("--name", required=True, help="node name; for a device, its device id")
    iss.add_argument("--site", required=True)
    iss.add_argument("--out", type=Path, default=None, help="where to write (default: --dir)")
    iss.add_argument("--host", action="append", default=[], help="extra DNS name or IP address (repeatable)")
    iss.add_argument("--days", type=int, default=397)
    iss.add_argument("--force", action="store_true", help="replace existing files")


def run(args: argparse.Namespace) -> int:
    """Run ``rehab certs init|issue``; 0 on success, 1 if a file exists, 2 on bad input."""
    try:
        if args.certs_command == "init":
            files = init_ca(args.dir, days=args.days, overwrite=args.force)
        else:
            files = issue(args.dir, role=args.role, name=args.name, site=args.site, out=args.out, hosts=args.host,
                          days=args.days, overwrite=args.force)
            print(f"common name {common_name(args.role, args.site, args.name)}")
    except CertificateExists as exc:
        print(exc, file=sys.stderr)
        return 1
    except FileNotFoundError as exc:
        print(f"no CA: {exc.filename} (run `rehab certs init --dir {args.dir}` first)", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"wrote {files.certificate} and {files.key}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m backend.deploy.certs``: the same as ``rehab certs``."""
    parser = argparse.ArgumentParser(prog="rehab certs", description=__doc__.split("\n", 1)[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())

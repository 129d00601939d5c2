"""nginx in front of a site's backends: one HTTPS origin, WebSocket upgrade, several backends.

:func:`render_nginx_conf` writes a whole ``nginx.conf`` that runs in the
foreground (``daemon off``) with its pid file, logs and temporary directories
under one directory of its own, so it needs no ``/etc/nginx`` nor
``/var/log/nginx`` and runs the same under systemd and in the tests::

    python -m backend.deploy.nginx --runtime-dir /var/lib/rehab/nginx \\
        --certificate /etc/rehab/tls/rehab.crt --certificate-key /etc/rehab/tls/rehab.key \\
        --backend 127.0.0.1:8000 --backend 127.0.0.1:8001 > /var/lib/rehab/nginx/rehab.conf
    nginx -p /var/lib/rehab/nginx -c /var/lib/rehab/nginx/rehab.conf -e /var/lib/rehab/nginx/error.log

``deploy/nginx/rehab.conf`` is :data:`EXAMPLE` rendered (a test keeps them equal).

What the proxy does, and what it leaves to the backends:

* TLS ends here; each request goes to a backend with ``X-Forwarded-Proto``
  and the browser's address in ``X-Forwarded-For``.  uvicorn takes both from a
  trusted proxy (``FORWARDED_ALLOW_IPS``, loopback by default), so the backend
  sees ``https``: its security headers then include HSTS and its login cookie
  is ``Secure`` (:mod:`backend.security_headers`).  The browser's own
  ``X-Forwarded-For`` is replaced, not extended: this proxy is the edge, and a
  client must not choose the address the login throttle and the audit log see.
* ``Host`` is passed as the browser sent it, port included: the 3-D view's
  page names its relay's ``wss://`` URL from it.
* Every location upgrades WebSockets (``/api/sessions/*/stream``,
  ``/api/viewer3d/ws/*``); backends are round-robin, and a request that is not
  idempotent is never retried on a second backend (nginx's default), so a
  session start is not sent twice.
* Nothing of a patient's goes to the proxy's disk: bodies are buffered in memory
  only, and the access log has no paths (they carry session and patient ids; the
  backend's own log has route templates).
* The backends set the security headers (:mod:`backend.security_headers`) and
  nginx passes them as they are, error responses included (its
  ``proxy_intercept_errors`` is off).  nginx's own error pages (502 when no
  backend answers, 504 when none answers in time, 413 for a body over the limit,
  400) are a short JSON ``{"detail": ...}`` of its own with the same headers
  (:data:`~backend.security_headers.APP_CSP`, nosniff, Referrer-Policy, HSTS):
  ``add_header ... always`` there only, since on a proxied response it would
  double the backend's headers, and two CSPs are both enforced (the 3-D view's
  page has a policy of its own).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import PurePosixPath

from backend.security_headers import APP_CSP, HSTS

__all__ = ["EXAMPLE", "render_nginx_conf", "main"]

#: The documented example inputs: ``deploy/nginx/rehab.conf`` is their rendering.
EXAMPLE = {
    "runtime_dir": "/var/lib/rehab/nginx",
    "certificate": "/etc/rehab/tls/rehab.crt",
    "certificate_key": "/etc/rehab/tls/rehab.key",
    "backends": ["127.0.0.1:8000", "127.0.0.1:8001"],
    "listen_host": "0.0.0.0",
    "port": 443,
    "server_name": "rehab.clinic.example",
    "redirect_port": 80,
}

# host:port, the host a name, an IPv4 address or a bracketed IPv6 one: nothing that
# could end an nginx directive.
_ADDRESS = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})$")
_NAME = re.compile(r"^[A-Za-z0-9.*_-]+$")
_UNSAFE = re.compile(r"[\s;{}\"'$\\#]")


def _address(value: str) -> str:
    m = _ADDRESS.match(value)
    if not m or not 0 < int(m.group(2)) < 65536:
        raise ValueError(f"not a host:port address: {value!r}")
    return value


def _path(value: str, what: str) -> str:
    value = str(value)
    if not PurePosixPath(value).is_absolute() or _UNSAFE.search(value):
        raise ValueError(f"{what} must be an absolute path without spaces or quotes: {value!r}")
    return value.rstrip("/") or "/"


def _quoted(value: str) -> str:
    # Inside an nginx "...": nothing that ends the string or expands a variable.
    if re.search(r'["$\\\n]', value):
        raise ValueError(f"cannot be quoted for nginx: {value!r}")
    return value


def _port(value: int, what: str) -> int:
    if not isinstance(value, int) or not 0 < value < 65536:
        raise ValueError(f"{what} must be a TCP port, got {value!r}")
    return value


def render_nginx_conf(
    *,
    runtime_dir: str,
    certificate: str,
    certificate_key: str,
    backends: Sequence[str],
    port: int = 8443,
    listen_host: str = "127.0.0.1",
    server_name: str = "_",
    redirect_port: int | None = None,
) -> str:
    """A complete ``nginx.conf`` for a site's backends behind one HTTPS origin.

    Parameters
    ----------
    runtime_dir : str
        Absolute directory for the pid file, the logs and nginx's temporary
        directories (nginx creates the latter when it starts).
    certificate, certificate_key : str
        Absolute paths of the TLS certificate chain and its key (PEM).
    backends : sequence of str
        The backends' ``host:port`` addresses (plain HTTP), at least one.
    port : int
        The HTTPS port.
    listen_host : str
        The address nginx listens on (``0.0.0.0`` for every interface).
    server_name : str
        The name the certificate is for (``_``: any).
    redirect_port : int, optional
        Also listen for plain HTTP on this port, answering with a redirect to HTTPS.

    Returns
    -------
    str
        The configuration, to run with ``nginx -p RUNTIME_DIR -c FILE -e RUNTIME_DIR/error.log``.

    Raises
    ------
    ValueError
        If a path is relative or could break the configuration, an address is
        not ``host:port``, a port is out of range, or there is no backend.

    Examples
    --------
    >>> conf = render_nginx_conf(runtime_dir="/tmp/n", certificate="/tmp/n/c.pem",
    ...                          certificate_key="/tmp/n/k.pem", backends=["127.0.0.1:8000"])
    >>> "listen 127.0.0.1:8443 ssl;" in conf and "server 127.0.0.1:8000;" in conf
    True
    >>> render_nginx_conf(runtime_dir="/tmp/n", certificate="c.pem", certificate_key="/k.pem", backends=["a:1"])
    Traceback (most recent call last):
    ...
    ValueError: certificate must be an absolute path without spaces or quotes: 'c.pem'
    """
    run = _path(runtime_dir, "runtime_dir")
    cert = _path(certificate, "certificate")
    key = _path(certificate_key, "certificate_key")
    if not backends:
        raise ValueError("at least one backend address is needed")
    servers = "\n".join(f"        server {_address(b)};" for b in backends)
    listen = _address(f"{listen_host}:{_port(port, 'port')}")
    if not _NAME.match(server_name):
        raise ValueError(f"not a server name: {server_name!r}")
    # The redirect names the HTTPS port unless it is the default one.
    https_authority = "$host" if port == 443 else f"$host:{port}"
    redirect = ""
    if redirect_port is not None:
        redirect_listen = _address(f"{listen_host}:{_port(redirect_port, 'redirect_port')}")
        redirect = f"""
    # Plain HTTP only to say where the console is.
    server {{
        listen {redirect_listen};
        server_name {server_name};
        return 308 https://{https_authority}$request_uri;
    }}
"""
    return f"""# nginx in front of the rehab console's backends (backend/deploy/nginx.py renders this file).
# Run: nginx -p {run} -c THIS_FILE -e {run}/error.log
daemon off;
# One worker serves thousands of connections: more than a site's consoles and viewers.
worker_processes 1;
pid {run}/nginx.pid;
error_log {run}/error.log warn;

events {{
    worker_connections 1024;
}}

http {{
    # Everything nginx writes goes under the runtime directory.
    client_body_temp_path {run}/client_body;
    proxy_temp_path {run}/proxy;
    fastcgi_temp_path {run}/fastcgi;
    uwsgi_temp_path {run}/uwsgi;
    scgi_temp_path {run}/scgi;
    # No paths nor query strings: they carry session and patient ids.
    log_format rehab '$remote_addr [$time_local] $request_method $status $body_bytes_sent $request_time';
    access_log {run}/access.log rehab;

    server_tokens off;
    default_type application/octet-stream;
    # The API takes small JSON bodies; kept in memory, never on the proxy's disk.
    client_max_body_size 1m;
    client_body_buffer_size 1m;
    # Responses (recordings, reports) are passed on as they come, never spooled to disk.
    proxy_max_temp_file_size 0;

    # A WebSocket's upgrade goes through; other requests keep the backend connection alive.
    map $http_upgrade $connection_upgrade {{
        default upgrade;
        '' '';
    }}

    # What nginx's own error pages say (a backend's errors pass through as they are).
    map $status $proxy_error_detail {{
        400 "bad request";
        413 "request body too large";
        502 "no backend answered";
        503 "no backend available";
        504 "no backend answered in time";
        default "the proxy could not pass the request on";
    }}

    upstream rehab_backends {{
{servers}
        keepalive 16;
    }}

    server {{
        listen {listen} ssl;
        server_name {server_name};

        ssl_certificate {cert};
        ssl_certificate_key {key};
        ssl_protocols TLSv1.2 TLSv1.3;
        ssl_session_cache shared:rehab_tls:1m;
        ssl_session_timeout 1h;

        location / {{
            proxy_pass http://rehab_backends;
            proxy_http_version 1.1;
            proxy_set_header Host $http_host;
            proxy_set_header X-Forwarded-Proto $scheme;
            proxy_set_header X-Forwarded-For $remote_addr;
            proxy_set_header Upgrade $http_upgrade;
            proxy_set_header Connection $connection_upgrade;
            proxy_connect_timeout 5s;
            # Longer than the slowest analysis request, and far longer than the gap
            # between uvicorn's WebSocket pings (20 s): an open live stream or 3-D view
            # is closed here only once its backend is gone.
            proxy_read_timeout 600s;
            proxy_send_timeout 600s;
        }}

        # nginx's own error pages, with the backends' security headers ("always": also
        # on an error status). Internal: the status stays the error's.
        error_page 400 413 500 502 503 504 /.proxy-error;
        location = /.proxy-error {{
            internal;
            default_type application/json;
            add_header Content-Security-Policy "{_quoted(APP_CSP)}" always;
            add_header X-Content-Type-Options nosniff always;
            add_header Referrer-Policy no-referrer always;
            add_header Strict-Transport-Security "{_quoted(HSTS)}" always;
            return 200 '{{"detail": "$proxy_error_detail ($status)"}}';
        }}
    }}
{redirect}}}
"""


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m backend.deploy.nginx``: print the configuration for the given inputs."""
    parser = argparse.ArgumentParser(prog="python -m backend.deploy.nginx", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runtime-dir", required=True)
    parser.add_argument("--certificate", required=True)
    parser.add_argument("--certificate-key", required=True)
    parser.add_argument("--backend", action="append", required=True, help="host:port of a backend; repeat for several")
    parser.add_argument("--port", type=int, default=8443)
    parser.add_argument("--listen-host", default="127.0.0.1")
    parser.add_argument("--server-name", default="_")
    parser.add_argument("--redirect-port", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        conf = render_nginx_conf(
            runtime_dir=args.runtime_dir, certificate=args.certificate, certificate_key=args.certificate_key,
            backends=args.backend, port=args.port, listen_host=args.listen_host, server_name=args.server_name,
            redirect_port=args.redirect_port,
        )
    except ValueError as exc:
        parser.error(str(exc))
    sys.stdout.write(conf)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

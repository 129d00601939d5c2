"""A backend behind a real nginx (Debian's: ``make test`` installs it), over HTTPS with a
certificate made here: the security headers, the ``Secure`` login cookie, a live session's
WebSocket through the proxy, the SPA in Chromium without a CSP violation; and none of the
HTTPS-only parts over plain HTTP to the backend itself.  nginx's own error pages (502,
504, 413) carry the same headers; two backends behind it take one login and its logout."""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import re
import socket
import ssl
import subprocess
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import connect

from backend.deploy.nginx import EXAMPLE, render_nginx_conf
from backend.security_headers import APP_CSP, HSTS
from backend.viewer3d.proxy import PAGE_CSP
from tests.browser.test_live_session import CHROMIUM, CHROMIUM_ARGS
from tests.conftest import PASSWORD, ROOT, Backend, free_port
from tests.integration.helpers import start_session

NGINX = "/usr/sbin/nginx"


def _self_signed(directory: Path) -> tuple[Path, Path]:
    """A certificate for 127.0.0.1 and its key, the certificate its own trust anchor."""
    cert, key = directory / "proxy.crt", directory / "proxy.key"
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    except ImportError:  # the openssl command line does the same
        subprocess.run(
            ["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
             "-keyout", str(key), "-out", str(cert), "-days", "2", "-subj", "/CN=127.0.0.1",
             "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
            check=True, capture_output=True,
        )
        return cert, key
    private = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "127.0.0.1")])
    now = dt.datetime.now(dt.timezone.utc)
    certificate = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(private.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=2))
        .add_extension(x509.SubjectAlternativeName([x509.IPAddress(ipaddress.ip_address("127.0.0.1")), x509.DNSName("localhost")]), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(private.public_key()), critical=False)
        .sign(private, hashes.SHA256())
    )
    cert.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
    key.write_bytes(private.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    key.chmod(0o600)
    return cert, key


@dataclass
class Proxy:
    """nginx in front of the test's backend: ``url`` is its HTTPS origin."""

    port: int
    redirect_port: int
    ssl_context: ssl.SSLContext
    error_log: Path

    @property
    def url(self) -> str:
        return f"https://127.0.0.1:{self.port}"

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, verify=self.ssl_context, timeout=30.0)

    def login(self, username: str = "therapist") -> tuple[httpx.Client, httpx.Response]:
        client = self.client()
        r = client.post("/api/auth/login", json={"username": username, "password": PASSWORD})
        assert r.status_code == 200, r.text
        return client, r


@contextmanager
def _nginx(directory: Path, backends: list[str], *, healthy: bool = True):
    """nginx in front of ``backends`` (``host:port``), rendered as deploy/README.md renders it.

    Ready once it proxies ``/api/health`` (``healthy``), or, for a proxy whose
    backends never answer, once its plain-HTTP redirect (no backend's) answers."""
    if not Path(NGINX).exists():
        pytest.fail("Debian's nginx is missing: `make test` installs it (apt-get install nginx)")
    run = directory / "nginx"
    run.mkdir()
    cert, key = _self_signed(directory)
    port, redirect_port = free_port(), free_port()
    conf = run / "rehab.conf"
    rendered = subprocess.run(
        [sys.executable, "-m", "backend.deploy.nginx", "--runtime-dir", str(run), "--certificate", str(cert),
         "--certificate-key", str(key), *(a for b in backends for a in ("--backend", b)), "--port", str(port),
         "--redirect-port", str(redirect_port)],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    conf.write_text(rendered.stdout)
    error_log = run / "error.log"
    process = subprocess.Popen([NGINX, "-p", str(run), "-c", str(conf), "-e", str(error_log)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    p = Proxy(port=port, redirect_port=redirect_port, ssl_context=ssl.create_default_context(cafile=str(cert)), error_log=error_log)
    try:
        deadline = time.monotonic() + 20
        with p.client() as client:
            while True:
                try:
                    if healthy and client.get("/api/health").status_code == 200:
                        break
                    if not healthy and httpx.get(f"http://127.0.0.1:{redirect_port}/", timeout=5.0).status_code == 308:
                        break
                except httpx.TransportError:
                    pass
                if process.poll() is not None or time.monotonic() > deadline:
                    log = error_log.read_text() if error_log.exists() else ""
                    raise RuntimeError(f"nginx was not ready within 20 s:\n{log}")
                time.sleep(0.1)
        yield p
    finally:
        process.terminate()  # SIGTERM: nginx's fast shutdown, its workers with it
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()


@pytest.fixture
def proxy(backend, tmp_path):
    with _nginx(tmp_path, [f"127.0.0.1:{backend.http_port}"]) as p:
        yield p


def _assert_browser_headers(response: httpx.Response, *, csp: str = APP_CSP, https: bool = True) -> None:
    h = response.headers
    assert h.get_list("content-security-policy") == [csp], (response.url, h)
    assert h["x-content-type-options"] == "nosniff"
    assert h["referrer-policy"] == "no-referrer"
    if https:
        assert h["strict-transport-security"] == HSTS
    else:
        assert "strict-transport-security" not in h


def _cookie_attributes(response: httpx.Response) -> set[str]:
    (cookie,) = [c for c in response.headers.get_list("set-cookie") if c.startswith("rehab_session=")]
    return {part.strip().lower() for part in cookie.split(";")[1:]}


def test_the_committed_example_is_the_renderers_output():
    committed = (ROOT / "deploy" / "nginx" / "rehab.conf").read_text()
    assert committed == render_nginx_conf(**EXAMPLE), "re-render deploy/nginx/rehab.conf (see backend/deploy/nginx.py)"
    assert "server 127.0.0.1:8000;" in committed and "server 127.0.0.1:8001;" in committed


def test_the_headers_and_a_secure_cookie_over_https_and_no_hsts_over_plain_http(backend, proxy):
    anonymous = proxy.client()
    spa = anonymous.get("/patients")  # a route of the SPA: its index.html
    assert spa.status_code == 200 and "<div id=\"root\">" in spa.text
    assert "frame-ancestors 'none'" in spa.headers["content-security-policy"]
    _assert_browser_headers(spa)
    asset = re.search(r'src="(/assets/[^"]+\.js)"', spa.text).group(1)
    _assert_browser_headers(anonymous.get(asset))
    _assert_browser_headers(anonymous.get("/api/health"))
    refused = anonymous.get("/api/patients")
    assert refused.status_code == 401
    _assert_browser_headers(refused)

    client, login = proxy.login()
    assert {"secure", "httponly", "samesite=strict", "path=/"} <= _cookie_attributes(login)
    _assert_browser_headers(login)
    # The 3-D view's page keeps its own policy (it is framed by the SPA), alone.
    page = client.get("/api/viewer3d/page/")
    assert page.status_code == 200, page.text
    _assert_browser_headers(page, csp=PAGE_CSP)
    # The backend sees the browser's scheme and host: the view's relay is wss on the proxy's port.
    url = client.get("/api/viewer3d", params={"session_id": "ab-12"}).json()["url"]
    assert url == f"/api/viewer3d/page/?websocket=wss://127.0.0.1:{proxy.port}/api/viewer3d/ws/ab-12"

    # Plain HTTP on the proxy only says where the console is.
    redirect = httpx.get(f"http://127.0.0.1:{proxy.redirect_port}/patients?x=1", timeout=10.0)
    assert redirect.status_code == 308
    assert redirect.headers["location"] == f"{proxy.url}/patients?x=1"
    for c in (anonymous, client):
        c.close()

    # Plain HTTP to the backend itself: the same headers but HSTS, the cookie not Secure.
    direct = backend.anonymous()
    _assert_browser_headers(direct.get("/patients"), https=False)
    _assert_browser_headers(direct.get("/api/health"), https=False)
    login = direct.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD})
    assert login.status_code == 200, login.text
    attributes = _cookie_attributes(login)
    assert {"httponly", "samesite=strict"} <= attributes and "secure" not in attributes


def _assert_proxy_error(response: httpx.Response, status: int) -> None:
    """One of nginx's own error pages: its JSON detail and the backends' headers."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/json"
    assert response.json()["detail"].endswith(f"({status})")
    _assert_browser_headers(response)


def test_nginxs_own_error_pages_carry_the_security_headers(tmp_path):
    # Nothing listens on the backend's port: 502 (and a body over 1 MB, 413, before any backend).
    dead = free_port()
    (tmp_path / "dead").mkdir()
    with _nginx(tmp_path / "dead", [f"127.0.0.1:{dead}"], healthy=False) as p, p.client() as client:
        _assert_proxy_error(client.get("/api/patients"), 502)
        _assert_proxy_error(client.get("/patients"), 502)  # the SPA's routes too
        _assert_proxy_error(client.post("/api/patients", content=b"x" * (2 << 20)), 413)

    # A backend that never accepts (its accept queue full: the kernel drops the proxy's SYN):
    # 504 once proxy_connect_timeout (5 s) passes.
    blackhole = socket.socket()
    blackhole.bind(("127.0.0.1", 0))
    blackhole.listen(0)
    filler = socket.create_connection(blackhole.getsockname())  # the one queued connection, never accepted
    (tmp_path / "blackhole").mkdir()
    try:
        with pytest.raises(OSError):
            socket.create_connection(blackhole.getsockname(), timeout=0.5).close()
        with _nginx(tmp_path / "blackhole", [f"127.0.0.1:{blackhole.getsockname()[1]}"], healthy=False) as p, p.client() as client:
            _assert_proxy_error(client.get("/api/patients"), 504)
    finally:
        filler.close()
        blackhole.close()


def test_a_login_through_the_proxy_holds_on_two_backends_and_a_logout_ends_it_on_both(postgres_server, tmp_path):
    """Two backends on one PostgreSQL behind one proxy: the login cookie is an opaque token
    whose session lives in the shared database, so either backend takes it, and a logout on
    one is refused by the other too once its 2 s login cache (SessionCache) expires."""
    url = postgres_server.create_database()
    site = f"t{uuid.uuid4().hex[:10]}"
    a = Backend(site, database_url=url)
    b = None
    try:
        b = Backend(site, database_url=url, user_ids=a.user_ids)
        with _nginx(tmp_path, [f"127.0.0.1:{a.http_port}", f"127.0.0.1:{b.http_port}"]) as p:
            client, _ = p.login()
            token = client.cookies["rehab_session"]
            served = [x.log_text().count(" backend.access INFO GET /api/patients 200") for x in (a, b)]
            assert all(client.get("/api/patients").status_code == 200 for _ in range(10))
            time.sleep(0.5)  # each backend writes its access line after it answered
            now = [x.log_text().count(" backend.access INFO GET /api/patients 200") for x in (a, b)]
            assert now[0] > served[0] and now[1] > served[1], (served, now)  # round-robin: both took the cookie

            assert client.post("/api/auth/logout").status_code == 204
            copied = p.client()  # the cookie a copy of the browser's would send
            deadline = time.monotonic() + 2.0 + 10.0  # the cache's ttl, and a busy machine's margin
            while True:
                statuses = [copied.get("/api/patients", headers={"Cookie": f"rehab_session={token}"}).status_code
                            for _ in range(6)]
                if set(statuses) == {401} or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            assert set(statuses) == {401}, statuses
            for c in (client, copied):
                c.close()
    finally:
        if b is not None:
            b.close()
        a.close()


def test_a_live_sessions_websocket_upgrades_through_the_proxy(backend, device_process, proxy):
    device_process()
    sid = start_session(backend, trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5})["id"]
    client, _ = proxy.login()
    cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items())
    url = f"wss://127.0.0.1:{proxy.port}/api/sessions/{sid}/stream"
    samples, states = 0, []
    with connect(url, ssl=proxy.ssl_context, open_timeout=10, additional_headers={"Cookie": cookie}) as ws:
        assert ws.response.status_code == 101
        deadline = time.monotonic() + 15
        while (samples < 50 or "running" not in states) and time.monotonic() < deadline:
            message = json.loads(ws.recv(timeout=5))
            if message["type"] == "telemetry":
                samples += len(message["samples"]["t_s"])
            elif message["type"] == "session":
                states.append(message["session"]["state"])
        assert samples >= 50 and "running" in states, (samples, states)
        # Stopped through the proxy too: the stream says so and the backend closes it.
        assert client.post(f"/api/sessions/{sid}/stop").status_code == 200
        while True:
            message = json.loads(ws.recv(timeout=10))
            if message["type"] == "session" and message["session"]["state"] == "stopped":
                break
    client.close()


@pytest.mark.browser
def test_the_spa_runs_over_https_through_the_proxy_without_a_csp_violation(backend, device_process, proxy):
    playwright = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make test` installs it (apt-get install chromium)")
    device_process()
    sid = start_session(backend, trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5})["id"]
    violations: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1400, "height": 900}, ignore_https_errors=True)
        # Every violation of every frame, whether or not it reaches the console.
        context.add_init_script("document.addEventListener('securitypolicyviolation', e => "
                                "console.error(`CSP violation: ${e.violatedDirective} ${e.blockedURI}`))")
        page = context.new_page()
        page.on("console", lambda m: violations.append(m.text) if "Content Security Policy" in m.text
                or m.text.startswith("CSP violation") else None)
        try:
            page.goto(proxy.url + "/login")
            page.get_by_test_id("login-username").fill("therapist")
            page.get_by_test_id("login-password").fill(PASSWORD)
            page.get_by_test_id("login-submit").click()
            playwright.expect(page.get_by_test_id("user-menu")).to_be_visible(timeout=10_000)
            (cookie,) = [c for c in context.cookies() if c["name"] == "rehab_session"]
            assert cookie["secure"] and cookie["httpOnly"] and cookie["sameSite"] == "Strict"

            page.goto(proxy.url + f"/patients/{backend.patient_id}")
            playwright.expect(page.get_by_test_id("patient-name")).to_be_visible(timeout=10_000)
            page.goto(proxy.url + f"/session/{sid}")  # its chart is fed by the wss stream
            playwright.expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=10_000)
            # An arrow function: Playwright evaluates it once (a string expression: on every poll, with eval).
            page.wait_for_function("() => document.querySelector('[data-testid=live-chart]')?.dataset.samples > 50",
                                   timeout=15_000)
            playwright.expect(page.get_by_test_id("live-gains-form")).to_be_visible(timeout=10_000)
            page.wait_for_timeout(500)  # the stability map's card draws meanwhile
        finally:
            context.close()
            browser.close()
    backend.client.post(f"/api/sessions/{sid}/stop")
    assert violations == []

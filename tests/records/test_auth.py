"""Login, logout, timeouts and the failed-login rate limit."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select, update

from backend.auth.models import AuthSession
from backend.timeutil import utcnow
from tests.conftest import PASSWORD


def test_login_sets_an_httponly_cookie_and_me_answers(api):
    client = api.client(None)
    r = client.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD})
    assert r.status_code == 200 and r.json()["user"]["role"] == "therapist"
    cookie = r.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=strict" in cookie
    assert client.get("/api/auth/me").json()["user"]["username"] == "therapist"


def test_wrong_password_and_unknown_user_look_the_same(api):
    client = api.client(None)
    a = client.post("/api/auth/login", json={"username": "therapist", "password": "wrong-password-1"})
    b = client.post("/api/auth/login", json={"username": "nobody-here", "password": "wrong-password-1"})
    assert a.status_code == b.status_code == 401
    assert a.json() == b.json() == {"detail": "invalid username or password"}


def test_more_than_five_failures_a_minute_answers_429(api):
    client = api.client(None)
    for _ in range(5):
        assert client.post("/api/auth/login", json={"username": "viewer", "password": "wrong-password-1"}).status_code == 401
    r = client.post("/api/auth/login", json={"username": "viewer", "password": PASSWORD})
    assert r.status_code == 429 and r.headers["retry-after"] == "60"
    # per account: from another address too
    other = api.client("admin")  # a different client address
    r = other.post("/api/auth/login", json={"username": "viewer", "password": PASSWORD})
    assert r.status_code == 429


def test_the_limit_is_per_address_too(api):
    client = api.client(None)
    for i in range(5):
        client.post("/api/auth/login", json={"username": f"guess{i}", "password": "wrong-password-1"})
    r = client.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD})
    assert r.status_code == 429


def test_logout_revokes_the_session_server_side(api):
    client = api.client(None)
    client.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD})
    token = client.cookies.get("rehab_session")
    assert client.post("/api/auth/logout").status_code == 204
    # the same token, replayed, is refused
    r = client.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 401


def _age_session(api, **fields) -> None:
    with api.db().session() as db:
        db.execute(update(AuthSession).values(**fields))
        db.commit()
    _changed_outside_the_app(api)


def _changed_outside_the_app(api) -> None:
    """The rows were changed behind the app's back: without this, its login cache
    would see the change only after its TTL (SessionCache, 2 s)."""
    api.app.state.auth_cache.clear()


def test_inactivity_timeout_is_30_minutes(api):
    client = api.client("therapist")
    _age_session(api, last_seen_at=utcnow() - timedelta(minutes=29))
    assert client.get("/api/auth/me").status_code == 200  # and this touch renews it
    with api.db().session() as db:
        seen = db.scalar(select(AuthSession.last_seen_at))
    assert utcnow() - (seen if seen.tzinfo else seen.replace(tzinfo=utcnow().tzinfo)) < timedelta(minutes=1)
    _age_session(api, last_seen_at=utcnow() - timedelta(minutes=31))
    assert client.get("/api/auth/me").status_code == 401


def test_absolute_lifetime_is_12_hours(api):
    client = api.client("therapist")
    _age_session(api, created_at=utcnow() - timedelta(hours=12, minutes=1), last_seen_at=utcnow())
    assert client.get("/api/auth/me").status_code == 401


def test_a_deactivated_user_is_logged_out(api):
    viewer = api.client("viewer")
    users = {u["username"]: u["id"] for u in api.client("admin").get("/api/users").json()}
    api.client("admin").patch(f"/api/users/{users['viewer']}", json={"active": False})
    assert viewer.get("/api/auth/me").status_code == 401


def test_background_polls_do_not_keep_a_login_alive(api):
    client = api.client("therapist")
    _age_session(api, last_seen_at=utcnow() - timedelta(minutes=29))
    assert client.get("/api/devices", headers={"X-Rehab-Background": "1"}).status_code == 200
    _age_session_by(api, minutes=2)  # two more idle minutes: 31 in all, polls or not
    assert client.get("/api/devices", headers={"X-Rehab-Background": "1"}).status_code == 401


def _age_session_by(api, *, minutes: float) -> None:
    with api.db().session() as db:
        for auth in db.scalars(select(AuthSession)):
            auth.last_seen_at = auth.last_seen_at - timedelta(minutes=minutes)
        db.commit()
    _changed_outside_the_app(api)


def test_the_login_cache_checks_the_limits_on_every_hit():
    """A cached login still times out to the second, and a hit that would renew it is a miss."""
    from backend.auth.models import AuthSession as Row
    from backend.auth.service import AuthPolicy, SessionCache
    from backend.user.models import User

    policy = AuthPolicy()
    cache = SessionCache(ttl_s=60.0)
    user = User(id=1, username="therapist", role="therapist", active=True)
    fresh = Row(id=7, user_id=1, created_at=utcnow(), last_seen_at=utcnow(), revoked_at=None)
    cache.put("token-a", (user, fresh), cache.generation)
    assert cache.get("token-a", policy=policy, activity=True) == (user, fresh)
    assert cache.get("token-b", policy=policy, activity=True) is None
    idle = Row(id=8, user_id=1, created_at=utcnow(), last_seen_at=utcnow() - timedelta(minutes=31), revoked_at=None)
    cache.put("token-c", (user, idle), cache.generation)
    assert cache.get("token-c", policy=policy, activity=False) is None  # timed out although cached
    renew = Row(id=9, user_id=1, created_at=utcnow(), last_seen_at=utcnow() - timedelta(seconds=45), revoked_at=None)
    cache.put("token-d", (user, renew), cache.generation)
    assert cache.get("token-d", policy=policy, activity=False) == (user, renew)
    assert cache.get("token-d", policy=policy, activity=True) is None  # goes to the database, which renews
    cache.forget_session(7)
    assert cache.get("token-a", policy=policy, activity=True) is None
    cache.put("token-a", (user, fresh), cache.generation)
    cache.forget_user(1)
    assert cache.get("token-a", policy=policy, activity=True) is None
    stale = SessionCache(ttl_s=0.0)
    stale.put("token-a", (user, fresh), stale.generation)
    assert stale.get("token-a", policy=policy, activity=True) is None  # older than the TTL
    before = cache.generation  # a lookup begins, reads the row as it was ...
    cache.forget_session(7)  # ... a logout commits meanwhile ...
    cache.put("token-a", (user, fresh), before)  # ... and its answer must not be cached
    assert cache.get("token-a", policy=policy, activity=True) is None


def test_a_logged_out_token_is_refused_at_once_although_it_was_cached(api):
    client = api.client("therapist")
    token = client.cookies.get("rehab_session")
    assert client.get("/api/auth/me").status_code == 200  # now in the cache
    assert client.post("/api/auth/logout").status_code == 204
    assert api.client(None).get("/api/auth/me", headers={"Authorization": f"Bearer {token}"}).status_code == 401

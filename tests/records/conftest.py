"""An in-process app on each database kind, with one logged-in client per role."""

from __future__ import annotations

import uuid

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.database.core import Database
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from tests.conftest import PASSWORD, USERS, free_port


class Api:
    def __init__(self, app, database_url: str):
        self.app = app
        self.database_url = database_url
        self.clients: dict[str, TestClient] = {}

    def client(self, name: str | None) -> TestClient:
        """A client logged in as ``name`` (None: anonymous)."""
        key = name or "anonymous"
        if key not in self.clients:
            client = TestClient(self.app, client=("10.0.0.%d" % (len(self.clients) + 10), 50000))
            if name:
                r = client.post("/api/auth/login", json={"username": name, "password": PASSWORD})
                assert r.status_code == 200, r.text
            self.clients[key] = client
        return self.clients[key]

    def db(self) -> Database:
        return self.app.state.db


@pytest.fixture
def api(database_url, tmp_path):
    settings = Settings(
        site=f"r{uuid.uuid4().hex[:8]}",
        zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"],
        data_dir=tmp_path / "data",
        database_url=database_url,
    )
    app = create_app(settings)
    with TestClient(app) as lifespan_client:
        db = app.state.db
        with db.session() as session:
            for name, role in USERS.items():
                create_user(session, spec=UserCreate(username=name, password=PASSWORD, role=role))
            session.commit()
        api = Api(app, database_url)
        api.clients["lifespan"] = lifespan_client
        yield api

"""Engine, session factory and declarative base.

SQLite in the data folder by default; PostgreSQL (or any SQLAlchemy URL) by
setting ``REHAB_DATABASE_URL``.  The schema is owned by Alembic
(``backend/database/migrations``), never by ``create_all``.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker

__all__ = ["Base", "Database", "REQUEST_SESSIONS", "alembic_config", "upgrade", "downgrade"]

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"


class Base(DeclarativeBase):
    """Base of every ORM model."""


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA journal_mode=WAL")  # readers do not wait for the writer
    # With WAL, NORMAL is safe against a crash of the process (a power cut may lose
    # the last commits, never corrupt the file) and saves an fsync per commit.
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute("PRAGMA busy_timeout=5000")
    cursor.close()


# A request holds its connection across several thread-pool calls (the user
# lookup, then the view), so requests in flight can hold every connection while
# the worker threads wait for one: a deadlock until pool_timeout. The web app
# therefore admits at most REQUEST_SESSIONS requests with a database session at
# a time (``Database.request_slots``, waited for in the event loop, not in a
# thread), fewer than the pool keeps open; the rest are for the recorder, the
# session manager and the background jobs. The pool keeps them all open: beyond
# pool_size, SQLAlchemy closes a connection when it comes back, and under a
# burst PostgreSQL then spent its time opening and closing connections.
REQUEST_SESSIONS = 32
_POOL = {"pool_size": REQUEST_SESSIONS + 8, "max_overflow": 20, "pool_timeout": 10}


def make_engine(url: str) -> Engine:
    """An engine for ``url``; SQLite gets foreign keys, WAL and a busy timeout."""
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, connect_args={"check_same_thread": False}, **_POOL)
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    # No pool_pre_ping: its extra round trip on every checkout was a fifth of a
    # request's time. A connection the server dropped fails one request; SQLAlchemy
    # then discards the whole pool, and pool_recycle retires idle connections before
    # a firewall or the server's idle timeout cuts them.
    return create_engine(url, pool_recycle=600, **_POOL)


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def upgrade(url: str, revision: str = "head") -> None:
    """Migrate the database at ``url`` up to ``revision``."""
    command.upgrade(alembic_config(url), revision)


def downgrade(url: str, revision: str = "base") -> None:
    """Migrate the database at ``url`` down to ``revision``."""
    command.downgrade(alembic_config(url), revision)


class Database:
    """One engine and its session factory."""

    def __init__(self, url: str):
        self.url = url
        self.engine = make_engine(url)
        self.sessionmaker = sessionmaker(self.engine, expire_on_commit=False)
        self._request_slots: asyncio.Semaphore | None = None

    @property
    def request_slots(self) -> asyncio.Semaphore:
        """Admission of web requests to the pool (created in the event loop that uses it)."""
        if self._request_slots is None:
            self._request_slots = asyncio.Semaphore(REQUEST_SESSIONS)
        return self._request_slots

    def session(self) -> Session:
        return self.sessionmaker()

    def dependency(self) -> Iterator[Session]:
        with self.sessionmaker() as session:
            yield session

    def dispose(self) -> None:
        self.engine.dispose()

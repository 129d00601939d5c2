"""The schema is Alembic's: it upgrades and downgrades on both databases and
matches the models."""

from __future__ import annotations

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import create_engine, inspect, text

from backend.database.core import downgrade, upgrade
from backend.database.models import Base


def test_upgrade_downgrade_upgrade(database_url):
    upgrade(database_url)
    engine = create_engine(database_url)
    assert {"users", "patients", "audit_log", "sessions"} <= set(inspect(engine).get_table_names())
    downgrade(database_url)
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    upgrade(database_url)
    with engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert diff == [], f"models and migrations differ: {diff}"
    engine.dispose()


def test_audit_log_refuses_update_and_delete(database_url):
    upgrade(database_url)
    engine = create_engine(database_url)
    with engine.begin() as c:
        c.execute(text(
            "INSERT INTO audit_log (at, actor_username, actor_role, action, target_type, target_id, ip, outcome) "
            "VALUES (CURRENT_TIMESTAMP, 'a', 'admin', 'login', 'user', '1', '127.0.0.1', 'ok')"
        ))
    for statement in ("UPDATE audit_log SET outcome = 'forged'", "DELETE FROM audit_log"):
        try:
            with engine.begin() as c:
                c.execute(text(statement))
        except Exception as exc:
            assert "append-only" in str(exc)
        else:
            raise AssertionError(f"{statement} was allowed")
    with engine.connect() as c:
        assert c.execute(text("SELECT outcome FROM audit_log")).scalars().all() == ["ok"]
    engine.dispose()

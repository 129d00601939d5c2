"""A throw-away PostgreSQL server for the test run (Debian's packages).

Started once per test session in a temporary folder, listening on loopback
only, stopped at the end (:class:`backend.deploy.postgres.PostgresServer`,
which ``rehab deploy demo`` runs too).
"""

from __future__ import annotations

from backend.deploy.postgres import PostgresServer

__all__ = ["PostgresServer"]

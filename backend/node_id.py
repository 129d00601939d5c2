"""This backend node's identity among the backends that share one database.

A random id kept in the data folder: stable across restarts of the same
backend (so that at start-up it knows which live session rows were its own,
:func:`backend.session.service.mark_orphaned_sessions`), different for every
data folder, so two backends on one machine are two nodes.
"""

from __future__ import annotations

import uuid
from pathlib import Path

__all__ = ["node_id", "owned_by"]

FILE_NAME = "node-id"


def node_id(data_dir: Path) -> str:
    """The node id kept in ``data_dir`` (made on first use).

    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> node_id(d) == node_id(d) and len(node_id(d)) == 32
    True
    """
    path = Path(data_dir) / FILE_NAME
    try:
        text = path.read_text().strip()
        if text:
            return text
    except FileNotFoundError:
        pass
    value = uuid.uuid4().hex
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(value + "\n")
    return value


def owned_by(column, node_id: str | None):
    """The SQL condition "this node's row" on a ``backend_node`` column.

    Rows from before nodes were recorded (null) count as this node's: one
    backend per database then.
    """
    mine = column.is_(None)
    return mine if node_id is None else mine | (column == node_id)

"""Free loopback ports for processes started together (the demo, the tests)."""

from __future__ import annotations

import socket

__all__ = ["free_port"]


def free_port(taken: set[int]) -> int:
    """A free loopback port not in ``taken``, which it is added to.

    The OS may hand a just-closed port out again; two servers started together
    would then clash, so the caller keeps the ports it already gave out.

    >>> taken = set()
    >>> free_port(taken) in taken
    True
    """
    while True:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in taken:
            taken.add(port)
            return port

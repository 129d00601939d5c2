"""The error a session request is refused with."""

from __future__ import annotations

__all__ = ["SessionError"]


class SessionError(Exception):
    """A request the session manager refuses; ``status`` is the HTTP code."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message

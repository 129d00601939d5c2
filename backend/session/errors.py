"""The error a session request is refused with."""

from __future__ import annotations

__all__ = ["SessionError"]


class SessionError(Exception):
    """A request the session manager refuses; ``status`` is the HTTP code."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message

    def __reduce__(self):
        # Raised in compute workers too (backend.identification.device_run.plan_job): it must unpickle.
        return (type(self), (self.status, self.message))

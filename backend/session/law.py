"""What a session loop needs from a device kind's controller: a control law.

The loop (:class:`~backend.session.runner.SessionRunner`) owns what every
device shares: frame validation, timing, the link watchdog, e-stop and stop
requests, events, telemetry. A *law* owns what is particular to a device kind
and a mode: which state channels it reads, what it commands, which samples it
keeps for the viewers, and when the patient's limits end a session.

A law is described by a picklable *spec* (sent to the session's worker
process) that builds the law there, for the device's control period.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

__all__ = ["LawFault", "ControlLaw", "LawSpec"]


class LawFault(Exception):
    """Raised by :meth:`ControlLaw.control` to end the session as faulted (the
    message is the stop reason: a patient limit crossed, a non-finite output)."""


class ControlLaw(Protocol):
    """One device kind's controller, stepped once per state frame."""

    def control(self, values: tuple[float, ...], t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The command for state ``values`` at ``t_s`` s into the session.

        Returns
        -------
        command : tuple of float
            The command frame's values (the loop clips them to the command
            schema's ranges and counts the clipping).
        row : tuple of float
            One telemetry sample, one value per name in the spec's ``channels``.

        Raises
        ------
        LawFault
            When the session must end (e.g. a force beyond the patient's limit).
        """

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Take new gains (already checked by the backend) from the next step on."""


class LawSpec(Protocol):
    """A picklable description of a law (what the worker process gets)."""

    #: Device kind the law drives (a key of ``STATE_SCHEMAS``).
    kind: str
    #: Names (with units) of a telemetry sample; the first is ``t_s``.
    channels: tuple[str, ...]
    #: The subset the live chart draws.
    viewer_channels: tuple[str, ...]

    def build(self, period_s: float) -> ControlLaw:
        """The law, for a device with control period ``period_s``."""

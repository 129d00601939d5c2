"""A session loop counts a command sent after its window as a missed deadline and as a late command."""

from __future__ import annotations

import time
from types import SimpleNamespace

from backend.session.runner import SessionRunner
from hardware.protocol.schemas import COMMAND_SCHEMAS

PERIOD_S = 0.016  # the rig: a command window of half a period, 8 ms


class _HoldLaw:
    """Commands the middle of every command channel's range."""

    def __init__(self, n: int):
        self.n = n

    def set_gains(self, gains):
        pass

    def control(self, values, t_s):
        return (0.0,) * self.n, (t_s,)


def _runner() -> tuple[SessionRunner, list[bytes]]:
    n = len(COMMAND_SCHEMAS["pneumatic"].channels)
    # No Zenoh session: only the control step is exercised, never start().
    runner = SessionRunner(session=None, site="s", device_id="d", period_s=PERIOD_S, law=_HoldLaw(n), kind="pneumatic",
                           channels=("t_s",), session_id="x")
    sent: list[bytes] = []
    runner._command_pub = SimpleNamespace(put=sent.append)
    return runner, sent


def test_a_command_after_its_window_is_a_late_command_and_a_missed_deadline():
    runner, sent = _runner()
    # Stamped "in the future": answered inside its window however long this machine stalls here.
    runner._control(SimpleNamespace(values=(0.0,) * 6, seq=1, t_ns=time.time_ns() + 10 ** 10), 0.0)
    stale_by_ns = int(runner.command_window_s * 1e9) + 4_000_000  # stamped 12 ms before the answer
    runner._control(SimpleNamespace(values=(0.0,) * 6, seq=2, t_ns=time.time_ns() - stale_by_ns), PERIOD_S)
    stats = runner.stats.as_dict()
    assert len(sent) == 2 and stats["commands"] == 2  # a late command still goes out: the device decides
    assert stats["late_commands"] == 1 and stats["missed_deadlines"] == 1, stats

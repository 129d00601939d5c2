"""A second SIGTERM while the first one's handler is still setting the stop event."""

from __future__ import annotations

import signal
import threading

from hardware.signals import set_on_signals


class _SecondSignalInsideSet(threading.Event):
    """An Event whose ``set`` meets the next signal while it holds its lock, as Python
    can run a handler between any two bytecodes of the main thread."""

    def __init__(self):
        super().__init__()
        self.handler = None

    def set(self):
        with self._cond:
            if self.handler is not None:
                handler, self.handler = self.handler, None
                handler(signal.SIGTERM, None)  # the second SIGTERM, inside the first's set
            self._flag = True
            self._cond.notify_all()


def _set_within(event: _SecondSignalInsideSet, handler, timeout_s: float = 5.0) -> bool:
    event.handler = handler
    t = threading.Thread(target=handler, args=(signal.SIGTERM, None), daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive() and event.is_set()


def test_a_second_signal_during_the_first_does_not_deadlock():
    previous = signal.getsignal(signal.SIGUSR1)
    try:
        event = _SecondSignalInsideSet()
        set_on_signals(event, (signal.SIGUSR1,))
        assert _set_within(event, signal.getsignal(signal.SIGUSR1))
    finally:
        signal.signal(signal.SIGUSR1, previous)


def test_the_lambda_it_replaces_deadlocked_there():
    # The handler the device node had: its nested call waits for the lock it holds.
    event = _SecondSignalInsideSet()
    assert not _set_within(event, lambda *_: event.set(), timeout_s=1.0)

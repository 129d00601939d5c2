"""How long a device holds its last valid command before it falls to its safe state.

The watchdog is a time per device kind, not a number of periods. This machine
class (a shared 2-core VM) stalls a loopback Zenoh round trip for 20-50 ms now
and then (``shared/tools/loop_limit.py zenoh``: p99 13.8 ms, max 29.9 ms idle;
command gaps of up to 53 ms with two CPU hogs, measured on the devices'
``command_gap_max_s``). A 3-period watchdog (30 ms at 10 ms) tripped on those
stalls and faulted sessions in the middle of therapy. The device rides through
a stall by *holding* the last valid command, and trips only when the hold lasts
longer than the plant can bear. Each value below comes from its plant's
dynamics and is at most :data:`MAX_WATCHDOG_S`:

``pneumatic`` (seed 002), 96 ms = 6 periods of T_PWM = 16 ms
    The command u_c is turned into target air masses that the chambers follow
    with the first-order lag tau_a = 0.2 s (rig profile ``seed-002``). In 96 ms
    the actuator force moves by at most 1 - exp(-0.096 / 0.2) = 38 % of a command
    step, so a held command and a fresh one differ by less than that share of
    one period's change: the hold is a delay well inside the actuator's own lag.
``knee_exo`` (seed 000), 80 ms = 8 periods of 10 ms
    The command is the carriage setpoint x_m: holding it holds the motor still,
    and the patient stays coupled through the series spring (the SEA's point).
    The shank and foot with the exoskeleton swing about the knee as a pendulum
    (Table 1: gamma2 = I2 + m2 Lcg2^2 + m3 L2^2 = 0.89 kg m^2, gravity
    (m2 Lcg2 + m3 L2) g = 17.9 N m/rad), a natural period of 1.4 s; 80 ms is
    under 6 % of it, and an eighth of the fastest designed swing (0.63 s).
``cable`` (seed 001), 80 ms = 8 periods of T = 10 ms
    The tensions may change by at most 2 N a period (the force-distribution
    step limit), so after 8 periods a fresh command differs from the held one
    by at most 16 N per cable, inside the [0.1, 100] N band the distribution
    keeps anyway.

A late command frame is never taken: the node takes a command only if it
answers one of the last :data:`FRESH_COMMAND_PERIODS` states (and its stamp is
no older than that), counts the others as ``late``, and keeps holding the one
it has. So no command older than 2 periods is ever taken, and none is applied
beyond the watchdog time after its arrival.
"""

from __future__ import annotations

__all__ = ["MAX_WATCHDOG_S", "WATCHDOG_S", "FRESH_COMMAND_PERIODS", "watchdog_s_for"]

#: No device kind holds a command longer than this [s].
MAX_WATCHDOG_S = 0.100

#: Hold time of the last valid command, per device kind [s] (see the module's text).
WATCHDOG_S = {
    "pneumatic": 0.096,
    "knee_exo": 0.080,
    "cable": 0.080,
}

#: A command is taken only if it answers a state at most this many periods old.
FRESH_COMMAND_PERIODS = 2


def watchdog_s_for(kind: str, period_s: float) -> float:
    """The watchdog time of a device kind [s]; 3 periods for a kind not listed.

    Parameters
    ----------
    kind : str
        Device kind (``pneumatic``, ``knee_exo``, ``cable``).
    period_s : float
        The device's control period [s].

    Returns
    -------
    float
        Never more than :data:`MAX_WATCHDOG_S`, never less than 2 periods.
    """
    value = WATCHDOG_S.get(kind, 3 * period_s)
    return min(MAX_WATCHDOG_S, max(value, 2 * period_s))

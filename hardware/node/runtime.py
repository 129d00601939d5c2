"""Device-node runtime: liveliness, info, state, commands, e-stop and watchdog.

One node serves one device.  Each control period it

1. reads the plant and publishes a state frame (sequence ``n``);
2. waits, at most ``command_wait_fraction`` of the period, for the command that
   answers state ``n`` (so the controller's output is applied in the same
   period, as the discrete model of seed 002 assumes);
3. applies the newest valid command, held through a late or lost one, or the
   safe state when the e-stop is latched or no valid command came for the
   kind's watchdog time (:mod:`hardware.node.watchdog`, timed from the last
   command's arrival, so the safe state follows it by exactly that long, not
   by that many ticks plus a waiting window);
4. lets the plant advance one period, publishes the blocks of its faster
   samples (EMG on ``emg``, a DAQ's on ``samples``) when it has them, and
   sleeps to its next tick, ``n * period + phase`` on the monotonic clock: a
   phase apart from the other nodes on its CPU (:mod:`hardware.phases`), kept
   through a stall.

A command's flags go to the plant with its values (``CommandFlags.FORCE``: the
pneumatic rig's force reference in its identification set-up).

The watchdog lives here, not in the backend: a dead backend, a lost link or a
stuck controller all end in the safe state without anyone's help.

It counts *device time*: the periods the node has run, and within the current
one the clock, up to a period. A stall of the node's own process (on a shared
VM the whole machine stops now and then for 50-100 ms) is no time without
commands: the node was not running either, and nor was the simulated plant.
Counted on the wall clock, such a stall tripped the watchdog the moment the
node resumed, though the next command was already on its way; it is still
counted (``overruns``) and shown.
"""

from __future__ import annotations

import gc
import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import zenoh

from hardware.node.plant import Plant
from hardware.node.watchdog import FRESH_COMMAND_PERIODS, MAX_WATCHDOG_S, watchdog_s_for
from hardware.phases import next_tick_s
from hardware.protocol import keys
from hardware.protocol.frames import (
    CommandFlags,
    CommandFrame,
    EmgFrame,
    EstopAction,
    EstopFrame,
    FrameDecodeError,
    StateFlags,
    StateFrame,
    decode,
    encode,
)
from hardware.protocol.validate import FrameValidator
from hardware.realtime import (
    LOOP_PRIORITY,
    PLANT_PRIORITY,
    boot_id,
    make_current_thread_realtime,
    promote_zenoh_threads,
    thread_ids,
)

__all__ = ["NodeStatus", "DeviceNode"]

log = logging.getLogger(__name__)

#: Events a node keeps in its status (the newest).
EVENTS_KEPT = 1000

#: Length of the EMG blocks a node publishes [s]. The cost of a block is mostly per
#: call, not per sample (the knee simulator's generator: about 1 ms for 20 samples,
#: 0.8 ms for 40, on a loaded 2-core VM), and so are the recorder's and the web relay's;
#: 40 ms is also how often a viewer gets telemetry (backend.session.views.SEND_INTERVAL_S).
#: Nothing closes a loop on EMG, so the longer block costs no control.
EMG_BLOCK_S = 0.04
#: Length of the DAQ sample blocks a node publishes on ``samples`` [s] (the
#: pneumatic rig's 16 ms period: one block of 16 samples a period).
SAMPLES_BLOCK_S = 0.02
#: A granted claim keeps the device for its session this long, until that session's
#: first command: a worker on a loaded machine takes seconds to start, and a start
#: that failed without giving the claim back frees the device after it.
CLAIM_HOLD_S = 20.0


@dataclass
class NodeStatus:
    """What the node did, for tests, the info queryable and logs."""

    ticks: int = 0
    overruns: int = 0  # periods that started late by more than a period
    commands_applied: int = 0
    commands_foreign: int = 0  # valid frames from a session that does not own the device
    commands_late: int = 0  # valid frames answering a state older than FRESH_COMMAND_PERIODS: not taken
    released: bool = False  # the owner ended its session with a RELEASE command (not a watchdog trip)
    releases: int = 0
    estop_frames: int = 0
    estop_rejected: int = 0
    safe_state: bool = True
    watchdog_tripped: bool = True
    estop_latched: bool = False
    safe_state_since_monotonic: float | None = None
    last_command_monotonic: float | None = None
    # The same two moments in device time (see the module's text) [s].
    safe_state_since_device_s: float | None = None
    last_command_device_s: float | None = None
    owner_tag: int | None = None
    # A session that was granted the device (its `claim` queryable) and has not
    # commanded yet: until claim_until_monotonic no other session may take it.
    claim_tag: int | None = None
    claim_until_monotonic: float = 0.0
    claims_granted: int = 0
    claims_refused: int = 0
    # Longest interval between two valid commands of one owner, and how many
    # intervals exceeded two periods: where a watchdog trip would come from.
    command_gap_max_s: float = 0.0
    command_gaps_over_2_periods: int = 0
    # The oldest state a taken command answered, in periods (at most FRESH_COMMAND_PERIODS).
    command_age_max_periods: int = 0
    realtime: bool = False  # the loop thread got SCHED_FIFO
    # The newest events (monotonic time, what): a bounded log, for tests and the info.
    events: deque = field(default_factory=lambda: deque(maxlen=EVENTS_KEPT))


class DeviceNode:
    """Run one device over Zenoh.

    Parameters
    ----------
    plant : Plant
        Simulator or real driver.
    device_id, site : str
        The device's name and the site (clinic) it belongs to.
    zenoh_config : zenoh.Config
        How to reach the router(s).
    watchdog_s : float, optional
        Time without a valid command before the safe state [s]; the last
        valid command is held until then. Default: the kind's
        (:func:`hardware.node.watchdog.watchdog_s_for`); at most
        :data:`~hardware.node.watchdog.MAX_WATCHDOG_S`.
    command_wait_fraction : float
        Share of the period to wait for the command answering this period's state.
    cpu : int, optional
        The CPU this node's process is pinned to (:func:`hardware.realtime.pin_process_to_cpu`,
        done by the command line), told in ``info`` so that a session's worker on this
        machine pins itself beside it.
    """

    def __init__(
        self,
        plant: Plant,
        *,
        device_id: str,
        site: str,
        zenoh_config: zenoh.Config,
        watchdog_s: float | None = None,
        command_wait_fraction: float = 0.8,
        cpu: int | None = None,
        phase_s: float | None = None,
    ):
        self.plant = plant
        self.cpu = cpu
        self.period_s = float(plant.info()["period_s"])
        if phase_s is not None and not 0 <= phase_s < self.period_s:
            raise ValueError(f"phase {phase_s} s outside [0, {self.period_s}) s")
        self.phase_s = phase_s
        self.device_id = keys.validate_name(device_id)
        self.site = keys.validate_name(site)
        if watchdog_s is None:
            watchdog_s = watchdog_s_for(plant.kind, self.period_s)
        if not 0 < watchdog_s <= MAX_WATCHDOG_S:
            raise ValueError(f"watchdog {watchdog_s} s outside (0, {MAX_WATCHDOG_S}] s")
        self.watchdog_s = float(watchdog_s)
        self.command_wait_fraction = command_wait_fraction
        self._zenoh_config = zenoh_config
        self.status = NodeStatus()
        # A late command is dropped, not taken (the one held is newer information
        # about what the controller wants than a stale frame is about the plant).
        self.command_validator = FrameValidator(
            plant.command_schema, CommandFrame, max_age_s=max(FRESH_COMMAND_PERIODS * self.period_s, 0.005)
        )
        self._lock = threading.Lock()
        self._command_event = threading.Event()
        self._latest_command: CommandFrame | None = None
        self._seq = 0
        self._tick_index = 0  # periods started
        self._tick_start: float | None = None  # monotonic start of the current one
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._session: zenoh.Session | None = None

    # -- lifecycle ---------------------------------------------------------------
    def start(self) -> None:
        """Open the Zenoh session, declare everything and start the loop thread."""
        threads_before = thread_ids()
        s = zenoh.open(self._zenoh_config)
        self._session = s
        key = lambda topic: keys.device_key(self.site, self.device_id, topic)  # noqa: E731
        self._state_pub = s.declare_publisher(key("state"), congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True)
        self._command_sub = s.declare_subscriber(key("command"), self._on_command)
        self._estop_sub = s.declare_subscriber(key("estop"), self._on_estop)
        self._info_q = s.declare_queryable(key("info"), self._on_info)
        self._claim_q = s.declare_queryable(key("claim"), self._on_claim)
        # Hints to a simulator (the cable robot's relaxed patient): only plants that take them.
        self._config_q = s.declare_queryable(key("config"), self._on_config) if hasattr(self.plant, "configure") else None
        self._token = s.liveliness().declare_token(key("alive"))
        # EMG, for plants that record it (the knee exoskeleton): blocks of a few
        # tens of milliseconds, on their own key so the control loop never waits.
        self._emg_pub = s.declare_publisher(key("emg")) if hasattr(self.plant, "read_emg") else None
        self._emg_seq = 0
        # DAQ samples faster than the period (the pneumatic rig's 1 kHz identification
        # data): blocks on their own key, as the EMG's.
        self._samples_pub = s.declare_publisher(key("samples")) if hasattr(self.plant, "read_samples") else None
        self._samples_seq = 0
        # Everything allocated so far lives as long as the node: keep it out of the
        # collector's passes, whose pauses would otherwise cost periods at 1 kHz.
        gc.collect()
        gc.freeze()
        # Real time only now that the set-up is done (hardware.realtime): Zenoh's
        # threads carry the commands in, the loop thread promotes itself.
        promote_zenoh_threads(started_since=threads_before)
        self._thread = threading.Thread(target=self._run, name=f"device-{self.device_id}", daemon=True)
        self._thread.start()
        log.info("device node %s/%s up, period %.4f s, CPU %s", self.site, self.device_id, self.period_s,
                 "any" if self.cpu is None else self.cpu)

    def stop(self) -> None:
        """Stop the loop (the plant is left in its safe state) and close Zenoh."""
        self._stop.set()
        self._command_event.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.plant.write(None)  # safe state before anything that may block
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> "DeviceNode":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- Zenoh callbacks (run on Zenoh's threads) -------------------------------
    def _on_command(self, sample: zenoh.Sample) -> None:
        frame = self.command_validator.accept(sample.payload.to_bytes())
        if frame is None:
            return
        with self._lock:
            st = self.status
            owner_gone = st.watchdog_tripped or st.owner_tag is None
            if st.owner_tag is not None and frame.session_tag != st.owner_tag and not owner_gone:
                st.commands_foreign += 1
                return
            if st.claim_tag is not None:
                if frame.session_tag != st.claim_tag and time.monotonic() < st.claim_until_monotonic:
                    st.commands_foreign += 1  # the device is promised to another session
                    return
                if frame.session_tag == st.claim_tag:
                    st.claim_tag = None  # taken up: from here the owner check holds
            if frame.flags & CommandFlags.RELEASE:
                # Honoured whatever its age: it only sends the device to its safe state.
                if frame.session_tag == st.owner_tag:
                    st.released = True
                    st.releases += 1
                    self._latest_command = None
                    self._command_event.set()
                return
            age_periods = (self._seq - frame.state_seq) % (1 << 32)
            if age_periods > FRESH_COMMAND_PERIODS:
                st.commands_late += 1  # the command held meanwhile stays
                return
            st.command_age_max_periods = max(st.command_age_max_periods, age_periods)
            now = time.monotonic()
            if st.owner_tag == frame.session_tag and st.last_command_monotonic is not None:
                gap_s = now - st.last_command_monotonic
                st.command_gap_max_s = max(st.command_gap_max_s, gap_s)
                if gap_s > 2 * self.period_s:
                    st.command_gaps_over_2_periods += 1
                    st.events.append((now, f"command gap {gap_s * 1e3:.1f} ms"))
            st.owner_tag = frame.session_tag
            st.released = False
            self._latest_command = frame
            st.last_command_monotonic = now
            st.last_command_device_s = self._device_time_s(now)
            if frame.state_seq == self._seq:
                self._command_event.set()

    def _on_estop(self, sample: zenoh.Sample) -> None:
        try:
            frame = decode(sample.payload.to_bytes())
        except FrameDecodeError:
            frame = None
        if not isinstance(frame, EstopFrame):
            with self._lock:
                self.status.estop_rejected += 1
            return
        with self._lock:
            st = self.status
            st.estop_frames += 1
            if frame.action == EstopAction.TRIGGER:
                if not st.estop_latched:
                    st.events.append((time.monotonic(), "estop"))
                st.estop_latched = True
            else:
                if st.estop_latched:
                    st.events.append((time.monotonic(), "rearm"))
                st.estop_latched = False
                self._latest_command = None
        self._command_event.set()

    def _on_info(self, query: zenoh.Query) -> None:
        info = self.plant.info()
        with self._lock:
            st = self.status
            info.update(
                {
                    "device_id": self.device_id,
                    "site": self.site,
                    "watchdog_s": self.watchdog_s,
                    "command_wait_fraction": self.command_wait_fraction,
                    "state_channels": self.plant.state_schema.as_dict(),
                    "command_channels": self.plant.command_schema.as_dict(),
                    # Where the node runs, for a worker on the same machine to share its CPU.
                    "placement": None if self.cpu is None else {"boot_id": boot_id(), "cpu": self.cpu},
                    "phase_s": self.phase_s,
                    "status": {
                        "ticks": st.ticks,
                        "overruns": st.overruns,
                        "safe_state": st.safe_state,
                        "estop_latched": st.estop_latched,
                        "commands_applied": st.commands_applied,
                        "commands_foreign": st.commands_foreign,
                        "commands_late": st.commands_late,
                        "releases": st.releases,
                        "claims_granted": st.claims_granted,
                        "claims_refused": st.claims_refused,
                        "command_gap_max_s": st.command_gap_max_s,
                        "command_gaps_over_2_periods": st.command_gaps_over_2_periods,
                        "command_age_max_periods": st.command_age_max_periods,
                        "realtime": st.realtime,
                        # On the machine's monotonic clock (CLOCK_MONOTONIC, shared by its processes).
                        "last_command_monotonic": st.last_command_monotonic,
                        "safe_state_since_monotonic": st.safe_state_since_monotonic,
                        "last_command_device_s": st.last_command_device_s,
                        "safe_state_since_device_s": st.safe_state_since_device_s,
                        "watchdog_tripped": st.watchdog_tripped,
                        "events": [(round(t, 4), e) for t, e in list(st.events)[-40:]],
                        "command_rejects": self.command_validator.counters.as_dict(),
                    },
                }
            )
        query.reply(query.key_expr, json.dumps(info).encode())

    def _on_claim(self, query: zenoh.Query) -> None:
        """Grant the device to one session at a time: the arbiter when several backends start sessions.

        Request ``{"session_tag": T}`` (or ``{"session_tag": T, "action": "release"}``
        to give back a claim that was not taken up). Granted when no other session
        owns the device (not released, and commanding it within the watchdog
        time) or holds a claim younger than :data:`CLAIM_HOLD_S`, and the e-stop
        is not latched.
        """
        try:
            request = json.loads(query.payload.to_bytes()) if query.payload is not None else {}
            tag = int(request["session_tag"])
            action = request.get("action", "claim")
            if action not in ("claim", "release"):
                raise ValueError(f"unknown action {action!r}")
        except (ValueError, KeyError, TypeError) as exc:  # json's errors are ValueErrors too
            query.reply(query.key_expr, json.dumps({"granted": False, "error": f"bad claim: {exc}"}).encode())
            return
        now = time.monotonic()
        with self._lock:
            st = self.status
            if action == "release":
                if st.claim_tag == tag:
                    st.claim_tag = None
                reply = {"granted": False, "released": True}
            elif st.estop_latched:
                st.claims_refused += 1
                reply = {"granted": False, "error": "e-stop latched"}
            elif st.owner_tag is not None and st.owner_tag != tag and not st.released and (
                not st.watchdog_tripped  # the loop still applies its commands
                # or its command was just taken, before the loop's next period cleared the trip
                or (st.last_command_monotonic is not None and now - st.last_command_monotonic < self.watchdog_s)
            ):
                st.claims_refused += 1
                reply = {"granted": False, "error": "controlled by another session"}
            elif st.claim_tag is not None and st.claim_tag != tag and now < st.claim_until_monotonic:
                st.claims_refused += 1
                reply = {"granted": False, "error": "claimed by another session that is starting"}
            else:
                st.claim_tag, st.claim_until_monotonic = tag, now + CLAIM_HOLD_S
                st.claims_granted += 1
                reply = {"granted": True}
        query.reply(query.key_expr, json.dumps(reply).encode())

    def _on_config(self, query: zenoh.Query) -> None:
        try:
            request = json.loads(query.payload.to_bytes()) if query.payload is not None else None
            reply = {"ok": True, "applied": self.plant.configure(request)}
        except ValueError as exc:  # json's errors are ValueErrors too
            reply = {"ok": False, "error": str(exc)}
        query.reply(query.key_expr, json.dumps(reply).encode())

    # -- the control period ----------------------------------------------------
    def _flags(self) -> StateFlags:
        st = self.status
        flags = StateFlags.NONE
        if st.safe_state:
            flags |= StateFlags.SAFE_STATE
        if st.estop_latched:
            flags |= StateFlags.ESTOP_LATCHED
        if st.watchdog_tripped:
            flags |= StateFlags.WATCHDOG_TRIPPED
        if not st.safe_state:
            flags |= StateFlags.COMMAND_ACTIVE
        return flags

    def _publish_emg(self) -> None:
        _first, block = self.plant.read_emg()
        if block.shape[1]:
            self._emg_seq = (self._emg_seq + 1) & 0xFFFFFFFF
            self._emg_pub.put(encode(EmgFrame(self._emg_seq, time.time_ns(), self.plant.emg_rate_hz, block)))

    def _publish_samples(self) -> None:
        _first, block = self.plant.read_samples()
        if block.shape[1]:
            self._samples_seq = (self._samples_seq + 1) & 0xFFFFFFFF
            self._samples_pub.put(encode(EmgFrame(self._samples_seq, time.time_ns(), self.plant.samples_rate_hz, block)))

    def _device_time_s(self, now: float) -> float:
        """Device time at monotonic ``now`` [s] (the caller holds the lock)."""
        if self._tick_start is None:
            return 0.0
        within = min(max(now - self._tick_start, 0.0), self.period_s)
        return (self._tick_index - 1) * self.period_s + within

    def _run(self) -> None:
        self.status.realtime = realtime = make_current_thread_realtime()
        self._emg_every = _emg_block_periods(self.period_s)
        self._samples_every = _block_periods(SAMPLES_BLOCK_S, self.period_s)
        period = self.period_s
        watchdog_s = self.watchdog_s
        next_deadline = time.monotonic()
        if self.phase_s is not None:
            next_deadline = next_tick_s(next_deadline, period, self.phase_s)
            self._stop.wait(max(0.0, next_deadline - time.monotonic()))
        while not self._stop.is_set():
            tick_start = time.monotonic()
            values = self.plant.read()
            with self._lock:
                self._tick_index += 1
                self._tick_start = tick_start
                self._seq = (self._seq + 1) & 0xFFFFFFFF
                seq = self._seq
                self._command_event.clear()
                last = self._latest_command
                frame = StateFrame(seq, time.time_ns(), self._flags(), last.seq if last else 0, values)
                answered = last is not None and last.state_seq == seq
                last_command_dev = self.status.last_command_device_s
                # What is left of the hold, in device time (which runs with the clock within a tick).
                hold_left_s = None if last_command_dev is None else watchdog_s - (self._device_time_s(tick_start) - last_command_dev)
            self._state_pub.put(encode(frame))
            if not answered:
                # Wait for this period's command, but never past the watchdog's deadline.
                wait_until = tick_start + self.command_wait_fraction * period
                if hold_left_s is not None:
                    wait_until = min(wait_until, tick_start + max(hold_left_s, 0.0))
                wait_s = wait_until - time.monotonic()
                if wait_s > 0:
                    self._command_event.wait(wait_s)
            with self._lock:
                st = self.status
                now = time.monotonic()
                device_now = self._device_time_s(now)
                last_command_at, last_command_dev = st.last_command_monotonic, st.last_command_device_s
                # "No valid command for the watchdog time", in device time from the last one.
                tripped = (st.released or last_command_dev is None
                           or device_now - last_command_dev >= watchdog_s - 1e-4 * period)
                newly_tripped = tripped and not st.watchdog_tripped
                if newly_tripped:
                    st.events.append((now, "released" if st.released else "watchdog"))
                st.watchdog_tripped = tripped
                safe = tripped or st.estop_latched or self._latest_command is None
                if safe and not st.safe_state:
                    st.safe_state_since_monotonic = now
                    st.safe_state_since_device_s = device_now
                    st.events.append((now, "safe_state"))
                st.safe_state = safe
                command = None if safe else self._latest_command.values
                command_flags = 0 if safe else self._latest_command.flags
                if command is not None:
                    st.commands_applied += 1
                st.ticks += 1
            if newly_tripped and self.status.released:
                log.info("device %s: released by its session, safe state", self.device_id)
            elif newly_tripped and self.status.commands_applied:
                rejects = self.command_validator.counters.as_dict()
                log.warning(
                    "device %s: watchdog tripped, no valid command for %.0f ms of device time (%.0f ms on the clock;"
                    " late %d, foreign %d, rejected %s)",
                    self.device_id, (device_now - (last_command_dev or device_now)) * 1e3,
                    (now - (last_command_at or now)) * 1e3, self.status.commands_late,
                    self.status.commands_foreign, {k: v for k, v in rejects.items() if v},
                )
            if newly_tripped:
                # The owner is gone: the next session numbers its commands from 1 again,
                # which the old sequence would reject as reordered for as many periods.
                self.command_validator.reset_sequence()
            self.plant.write(command, command_flags)
            # The frames of this period are out and in. A simulator's physics (the knee's
            # takes about a millisecond) runs below every loop and Zenoh thread, so that it
            # never holds another session's frames: the CPU is shared with them (hardware.realtime).
            lowered = realtime and make_current_thread_realtime(PLANT_PRIORITY)
            self.plant.advance(period)
            if self._emg_pub is not None and self.status.ticks % self._emg_every == 0:
                self._publish_emg()
            if self._samples_pub is not None and self.status.ticks % self._samples_every == 0:
                self._publish_samples()
            if lowered:
                make_current_thread_realtime(LOOP_PRIORITY)
            next_deadline += period
            delay = next_deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period:
                # Far behind (the machine stalled): count it and skip the ticks missed rather
                # than burst, on the same grid (its phase keeps it apart from its CPU's other nodes).
                self.status.overruns += 1
                now = time.monotonic()
                self.status.events.append((now, f"overrun {-delay * 1e3:.1f} ms"))
                next_deadline = next_tick_s(now, period, next_deadline % period)
                time.sleep(max(0.0, next_deadline - time.monotonic()))


def _emg_block_periods(period_s: float) -> int:
    return _block_periods(EMG_BLOCK_S, period_s)


def _block_periods(block_s: float, period_s: float) -> int:
    return max(1, round(block_s / period_s))


def trigger_estop_payload(seq: int = 1, source_tag: int = 0) -> bytes:
    """An e-stop TRIGGER frame, for tools and tests."""
    return encode(EstopFrame(seq, time.time_ns(), EstopAction.TRIGGER, source_tag))

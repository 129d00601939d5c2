"""Seed 003's identification set-up on the simulated pneumatic rig: the cylinder in
force control under the sole of the 3-DOF leg, its 1 kHz DAQ, and the plant's
set-up switch (configure, wrong-mode commands, ``--leg``).

The node-level test runs a node in this process against a loopback Zenoh router;
it asserts on what arrives and the node's counters, never on wall-clock times."""

from __future__ import annotations

import json
from dataclasses import asdict
import math
import threading
import time

import numpy as np
import pytest
import zenoh

from hardware.node import cli
from hardware.node.plant import SimulatedPneumaticRig, make_plant, parse_leg_parameters
from hardware.node.runtime import DeviceNode
from hardware.plants.leg3dof import (
    TABLE2_GEOMETRY,
    TABLE3_NOMINAL,
    configuration_angles_rad,
    foot_position,
    rest_angles_for_pose,
    static_equilibrium,
)
from hardware.profiles import load_rig_profile
from hardware.protocol import keys
from hardware.protocol.frames import CommandFlags, CommandFrame, EmgFrame, StateFrame, decode, encode
from hardware.protocol.schemas import PNEUMATIC_STATE
from hardware.sim.force_loop_rig import ForceLoopRig, ForceLoopRigConfig, parse_configuration
from hardware.zenoh_config import make_config
from tests.conftest import free_port

PERIOD_S = 0.016
TAU_A_S = 0.2
K_AIR = 10000.0
POSE_2 = tuple(float(v) for v in configuration_angles_rad(2))
IDENT = {"setup": "identification", "configuration": "2", "force_gain": 10.0}


def _rig(kp: float, *, noise: bool = True, **kw) -> ForceLoopRig:
    quiet = {} if noise else {"force_noise_std_N": 0.0, "displacement_noise_std_m": 0.0}
    settings = {"tau_a_s": TAU_A_S, "air_stiffness_N_per_m": K_AIR, "period_s": PERIOD_S, **quiet, **kw}
    return ForceLoopRig(ForceLoopRigConfig(POSE_2, force_gain=kp, **settings))


def _plant(**kw) -> SimulatedPneumaticRig:
    return make_plant("pneumatic", period_s=PERIOD_S, profile=load_rig_profile("seed-002"), **kw)


# -- the physics -------------------------------------------------------------------------


@pytest.mark.parametrize("kp", [0.0, 3.0, 10.0])
def test_each_period_the_loop_shrinks_the_error_by_a_minus_kp_times_1_minus_a(kp):
    # Without the air spring the force does not see the leg: per period the firmware's
    # target r + kp (r - F) and the lag tau_a give e_{n+1} = (a - kp (1 - a)) e_n exactly.
    rig = _rig(kp, noise=False, air_stiffness_N_per_m=0.0)
    rig.apply(20.0)
    errors = []
    for _ in range(6):
        rig.advance(PERIOD_S)
        errors.append(20.0 - rig.force_N)
    a = math.exp(-PERIOD_S / TAU_A_S)
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    np.testing.assert_allclose(ratios, a - kp * (1 - a), rtol=1e-9, atol=1e-12)


def test_the_loop_tracks_a_constant_reference_with_no_steady_state_error():
    rig = _rig(10.0)
    rig.apply(20.0)
    rig.advance(5.0)
    rig.read_samples()
    rig.advance(1.0)
    _first, block = rig.read_samples()
    # G2 has unit DC gain and r is fed forward: at rest the force is r, whatever kp.
    assert abs(block[0].mean() - 20.0) < 0.1, block[0].mean()
    # The leg stands where 20 N on the sole holds it (the exact nonlinear equilibrium).
    rest = rest_angles_for_pose(TABLE2_GEOMETRY, TABLE3_NOMINAL, np.array(POSE_2))
    q = static_equilibrium(TABLE2_GEOMETRY, TABLE3_NOMINAL, rest, force_N=20.0, initial=np.array(POSE_2))
    expected_m = -(foot_position(TABLE2_GEOMETRY, q) - foot_position(TABLE2_GEOMETRY, np.array(POSE_2)))
    assert 0.01 < expected_m < 0.05
    assert block[1].mean() == pytest.approx(expected_m, rel=0.01)


@pytest.mark.parametrize("kp", [2.0, 10.0])
def test_a_moving_foot_costs_k_air_tau_a_v_divided_by_1_plus_kp(kp):
    # While the leg creeps towards its new rest (seconds: the air spring is ten times
    # stiffer than the leg's foot), the quasi-steady error is k_air tau_a v / (1 + kp).
    rig = _rig(kp, noise=False)
    rig.apply(20.0)
    rig.advance(1.008)
    ratios = []
    for _ in range(120):  # 1 s to 2.9 s
        rig.advance(PERIOD_S)
        v = rig.leg.velocity_m_per_s()
        assert v > 0  # still rising
        ratios.append((20.0 - rig.force_N) * (1.0 + kp) / (K_AIR * TAU_A_S * v))
    assert 0.9 < min(ratios) and max(ratios) < 1.1, (min(ratios), max(ratios))


def test_without_gain_the_air_spring_makes_the_force_slow():
    # kp = 0: the force's time constant is about tau_a (1 + k_air / k_foot), over 2 s.
    slow, fast = _rig(0.0, noise=False), _rig(10.0, noise=False)
    for rig in (slow, fast):
        rig.apply(20.0)
        rig.advance(1.008)
    assert slow.force_N < 15.0 < 18.0 < fast.force_N


def test_the_safe_state_vents_the_force_with_tau_a_when_the_foot_is_still():
    rig = _rig(10.0, noise=False, air_stiffness_N_per_m=0.0)
    rig.apply(30.0)
    rig.advance(64 * PERIOD_S)
    f0 = rig.force_N
    rig.apply(None)  # from the next period start on: the firmware acts every T
    rig.advance(25 * PERIOD_S)
    assert rig.target_N == 0.0  # the valves vent towards no force
    assert rig.force_N == pytest.approx(f0 * math.exp(-25 * PERIOD_S / TAU_A_S), rel=1e-9)


def test_the_safe_state_brings_force_and_displacement_back_towards_zero():
    rig = _rig(10.0)
    rig.apply(30.0)
    rig.advance(3.0)
    assert rig.force_N > 25.0 and rig.displacement_m() > 0.02
    rig.apply(None)
    forces, displacements = [], []
    for _ in range(12):
        rig.advance(1.0)
        _first, block = rig.read_samples()
        forces.append(block[0, -200:].mean())
        displacements.append(block[1, -200:].mean())
    # The leg settling back compresses the air, so the force vents with about
    # tau_a (1 + k_air / k_foot), seconds rather than tau_a: but it gets there.
    assert np.all(np.diff(forces) < 0.5) and np.all(np.diff(displacements) < 5e-5)
    assert abs(forces[-1]) < 0.7 and abs(displacements[-1]) < 1e-3, (forces, displacements)


def test_samples_come_at_1_kHz_16_a_period_and_drain():
    rig = _rig(10.0)
    assert rig.samples_rate_hz == 1000.0
    rig.apply(5.0)
    seen = 0
    for n in range(1, 11):
        rig.advance(PERIOD_S)
        first, block = rig.read_samples()
        assert first == seen and block.shape == (2, 16)
        seen += block.shape[1]
    assert rig.samples_produced == 160 and rig.t_s == pytest.approx(0.16)
    first, block = rig.read_samples()
    assert (first, block.shape) == (160, (2, 0))
    rig.advance(3 * PERIOD_S)  # chunks of any length: the firmware still acts at period starts
    assert rig.read_samples()[1].shape == (2, 48)
    with pytest.raises(ValueError, match="substeps"):
        rig.advance(0.0015)


def test_an_undrained_buffer_keeps_the_newest_and_shows_the_gap():
    rig = _rig(0.0, buffer_s=0.1)
    rig.advance(0.16)
    first, block = rig.read_samples()
    assert (first, block.shape) == (60, (2, 100))
    rig.advance(PERIOD_S)
    assert rig.read_samples()[0] == 160


def test_the_recorded_force_is_the_one_the_leg_feels_next():
    rig = _rig(10.0, noise=False)
    rig.apply(20.0)
    rig.advance(PERIOD_S)
    _first, block = rig.read_samples()
    assert block[0, -1] == rig.force_N == rig.leg.force_N


def test_configuration_labels_and_refusals():
    assert parse_configuration(4) == ("4", (75.0, 10.0, -82.0))
    for bad in ("5", "custom:1,2", "custom:200,0,0", "custom:a,b,c", "", None, True):
        with pytest.raises(ValueError, match="configuration"):
            parse_configuration(bad)


# -- the plant's set-ups --------------------------------------------------------------------


def test_configure_identification_answers_the_setup_and_info_shows_it():
    plant = _plant()
    info = plant.info()
    assert info["setup"] == {"name": "admittance"}
    assert info["config"] == {"setup": ["admittance", "identification"], "leg_geometry": ["simulated patient"]}
    assert info["samples"] == {"channels": ["force_N", "displacement_m"], "units": ["N", "m"], "sample_rate_hz": 1000.0}
    assert info["leg_model"] == TABLE3_NOMINAL.as_dict() and info["leg_model_source"] == "simulated truth"
    assert plant.read_samples()[1].shape == (2, 0)
    applied = plant.configure({"setup": "identification", "configuration": "custom:95,20,-95", "force_gain": 10})
    loop = {"kp": 10.0, "tau_a_s": 0.2, "air_stiffness_N_per_m": 10000.0, "period_s": 0.016, "substep_s": 0.001}
    assert applied == {"setup": "identification", "configuration": "custom:95,20,-95", "angles_deg": [95.0, 20.0, -95.0],
                       "force_loop": loop, "leg_geometry": asdict(TABLE2_GEOMETRY)}
    assert plant.info()["setup"] == {"name": "identification", "configuration": "custom:95,20,-95",
                                     "angles_deg": [95.0, 20.0, -95.0], "force_loop": loop}
    json.dumps(plant.info())
    # A simulated rig takes the treated patient's segments as a hint; a bad one is refused.
    plant.configure({"setup": "admittance"})
    shorter = {**asdict(TABLE2_GEOMETRY), "shank_length_m": 0.40}
    applied = plant.configure({"setup": "identification", "configuration": "2", "force_gain": 10, "leg_geometry": shorter})
    assert applied["leg_geometry"] == shorter and plant.info()["leg_geometry"] == shorter
    with pytest.raises(ValueError, match="leg_geometry"):
        plant.configure({"setup": "identification", "configuration": "2", "force_gain": 10, "leg_geometry": {"x": 1}})
    assert plant.configure({"setup": "admittance"}) == {"setup": "admittance"}
    assert plant.info()["setup"] == {"name": "admittance"}


@pytest.mark.parametrize("request_", [
    None, "identification", {}, {"setup": "position"},
    {"setup": "admittance", "force_gain": 1},
    {"setup": "identification", "configuration": "2"},
    {"setup": "identification", "force_gain": 1.0},
    {"setup": "identification", "configuration": "7", "force_gain": 1.0},
    {"setup": "identification", "configuration": "custom:95,20", "force_gain": 1.0},
    {"setup": "identification", "configuration": "2", "force_gain": -0.1},
    {"setup": "identification", "configuration": "2", "force_gain": 50.5},
    {"setup": "identification", "configuration": "2", "force_gain": math.nan},
    {"setup": "identification", "configuration": "2", "force_gain": True},
    {"setup": "identification", "configuration": "2", "force_gain": "10"},
    {"setup": "identification", "configuration": "2", "force_gain": 1.0, "seed": 3},
])
def test_configure_refuses_anything_else(request_):
    plant = _plant()
    with pytest.raises(ValueError):
        plant.configure(request_)
    assert plant.info()["setup"] == {"name": "admittance"}


def test_a_pose_the_leg_cannot_hold_is_refused():
    plant = _plant(leg=parse_leg_parameters("K3=0.5"))
    with pytest.raises(ValueError, match="not stable"):
        plant.configure({"setup": "identification", "configuration": "custom:90,0,-170", "force_gain": 1.0})


def test_no_setup_change_while_a_session_drives_the_rig():
    plant = _plant()
    plant.configure(IDENT)
    plant.write((10.0, 0.0), CommandFlags.FORCE)
    for request in ({"setup": "admittance"}, {**IDENT, "configuration": "3"}):
        with pytest.raises(ValueError, match="session"):
            plant.configure(request)
    assert plant.info()["setup"]["configuration"] == "2"
    plant.write(None)  # the session ends (released or watchdog): safe state
    assert plant.configure({**IDENT, "configuration": "3"})["configuration"] == "3"


def test_force_commands_drive_the_leg_and_wrong_mode_commands_go_safe():
    plant = _plant()
    plant.write((50.0, 0.0), CommandFlags.FORCE)  # FORCE in the admittance set-up
    assert plant.wrong_mode_commands == 1 and plant.sim.safe_state
    plant.write(None)
    plant.configure(IDENT)
    ranges = [(c.minimum, c.maximum) for c in PNEUMATIC_STATE.channels]
    for _ in range(150):
        plant.write((20.0, 0.0), CommandFlags.FORCE)
        plant.advance(PERIOD_S)
        values = plant.read()
        assert len(values) == len(ranges) and all(lo <= v <= hi for v, (lo, hi) in zip(values, ranges))
    x, v, force, p1, p2, target = plant.read()
    assert x > 0.01 and abs(force - 20.0) < 3.0 and (p1, p2) == (2.0e5, 2.0e5) and target > 0
    first, block = plant.read_samples()
    assert (first, block.shape) == (0, (2, 150 * 16))
    assert plant.wrong_mode_commands == 1
    for _ in range(5):  # an admittance command (no FORCE) in the identification set-up
        plant.write((20.0, 0.0), 0)
        plant.advance(PERIOD_S)
    assert plant.wrong_mode_commands == 6 and plant.read()[5] == 0.0  # target 0: the safe state


def test_readings_stay_in_the_schema_ranges_when_the_foot_goes_far():
    plant = _plant(leg=parse_leg_parameters("K1=20,K2=10,K3=5"))
    plant.configure({**IDENT, "configuration": "1"})
    for _ in range(200):
        plant.write((1000.0, 0.0), CommandFlags.FORCE)
        plant.advance(PERIOD_S)
        values = plant.read()
        assert all(c.minimum <= v <= c.maximum for v, c in zip(values, PNEUMATIC_STATE.channels)), values
    assert plant.read()[0] == PNEUMATIC_STATE.channels[0].maximum  # the potentiometer's span


def test_sample_indices_go_on_across_setups():
    plant = _plant()
    plant.configure(IDENT)
    plant.advance(10 * PERIOD_S)
    plant.configure({"setup": "admittance"})
    first, block = plant.read_samples()
    assert (first, block.shape) == (160, (2, 0))
    plant.configure(IDENT)
    plant.advance(PERIOD_S)
    first, block = plant.read_samples()
    assert (first, block.shape) == (160, (2, 16))


def test_the_other_plants_take_and_ignore_flags():
    for kind, command in (("knee_exo", (-0.05, 1.0, 0.0)), ("cable", (10.0, 10.0, 10.0, 10.0))):
        plant = make_plant(kind, period_s=0.01)
        plant.write(command, CommandFlags.FORCE)
        plant.advance(0.01)
        plant.write(None)


# -- the command line ------------------------------------------------------------------------


def test_leg_parameters_from_the_command_line():
    leg = parse_leg_parameters("K1=210,C2=18, J3=0.006")
    assert leg.as_dict() == {**TABLE3_NOMINAL.as_dict(), "K1": 210.0, "C2": 18.0, "J3": 0.006}
    assert _plant(leg=leg).info()["leg_model"]["K1"] == 210.0
    for bad, match in (("K4=1", "K4"), ("K1=0", "positive"), ("C1=-3", "positive"), ("J1=abc", "positive"),
                       ("K1=inf", "positive"), ("K1", "NAME=VALUE"), ("K1=1,K1=2", "twice"), ("", "NAME=VALUE")):
        with pytest.raises(ValueError, match=match):
            parse_leg_parameters(bad)


@pytest.mark.parametrize("argv, message", [
    (["--kind", "pneumatic", "--leg", "K9=1"], "--leg: bad leg parameter 'K9=1'"),
    (["--kind", "pneumatic", "--leg", "K1=-5"], "--leg: leg parameter K1='-5': must be a positive number"),
    (["--kind", "cable", "--leg", "K1=5"], "--leg: the 3-DOF leg is the pneumatic rig's"),
])
def test_a_bad_leg_on_the_command_line_exits_with_the_message(argv, message):
    with pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--id", "rig-1", "--cpu", "none"])
    assert str(exc.value).startswith(message), str(exc.value)


# -- over Zenoh --------------------------------------------------------------------------------


@pytest.fixture
def link():
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = zenoh.open(make_config(mode="router", listen=[endpoint]))
    site = f"fl{port}"
    plant = _plant()
    node = DeviceNode(plant, device_id="rig-1", site=site, zenoh_config=make_config(mode="peer", connect=[endpoint]))
    node.start()
    client = zenoh.open(make_config(mode="peer", connect=[endpoint]))
    yield node, client, lambda topic: keys.device_key(site, "rig-1", topic)
    client.close()
    node.stop()
    router.close()


def _ask(client, key: str, payload) -> dict:
    for _ in range(20):  # the queryable may not have reached the client yet
        for reply in client.get(key, payload=json.dumps(payload).encode(), timeout=5.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
        time.sleep(0.1)
    raise AssertionError(f"no reply on {key}")


def test_identification_over_zenoh_force_commands_in_samples_out(link):
    node, client, key = link
    answer = _ask(client, key("config"), IDENT)
    assert answer["ok"] and answer["applied"]["setup"] == "identification", answer
    assert answer["applied"]["force_loop"]["kp"] == 10.0
    refused = _ask(client, key("config"), {**IDENT, "configuration": "9"})
    assert not refused["ok"] and "configuration '9'" in refused["error"], refused
    info = _ask(client, key("info"), None)
    assert info["setup"]["name"] == "identification" and info["samples"]["sample_rate_hz"] == 1000.0

    latest = {"seq": None}
    seen = threading.Event()
    blocks: list[EmgFrame] = []

    def on_state(sample):
        frame = decode(sample.payload.to_bytes())
        if isinstance(frame, StateFrame):
            latest["seq"] = frame.seq
            seen.set()

    def on_samples(sample):
        blocks.append(decode(sample.payload.to_bytes()))

    subs = [client.declare_subscriber(key("state"), on_state), client.declare_subscriber(key("samples"), on_samples)]
    pub = client.declare_publisher(key("command"))
    assert seen.wait(10.0), "no state frame from the node"
    n = 0
    deadline = time.monotonic() + 60.0
    while node.status.commands_applied < 150:  # about 2.4 s of device time at 20 N
        assert time.monotonic() < deadline, node.status
        n += 1
        pub.put(encode(CommandFrame(n, time.time_ns(), 0xF0CE, latest["seq"], int(CommandFlags.FORCE), (20.0, 0.0))))
        time.sleep(PERIOD_S / 2)
    deadline = time.monotonic() + 20.0
    while sum(b.samples.shape[1] for b in blocks) < 150 * 16:
        assert time.monotonic() < deadline, len(blocks)
        time.sleep(0.05)
    for sub in subs:
        sub.undeclare()
    assert all(isinstance(b, EmgFrame) and b.sample_rate_hz == 1000.0 and b.samples.shape[0] == 2 for b in blocks)
    assert all(b.samples.shape[1] % 16 == 0 for b in blocks)  # whole periods of 1 ms samples
    seqs = [b.seq for b in blocks]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    samples = np.concatenate([b.samples for b in blocks], axis=1)
    assert np.all(np.isfinite(samples))
    assert samples[0].max() > 15.0 and samples[1].max() > 0.005  # the force rose, the foot went up
    assert node.plant.wrong_mode_commands == 0

"""Command line of a device node: ``rehab device --kind pneumatic --id rig-1``.

In a router mesh with mutual TLS the node presents its device certificate to its
site's router: ``--tls-ca``, ``--tls-cert``, ``--tls-key`` (or the
``REHAB_ZENOH_TLS_*`` variables, :func:`hardware.zenoh_config.tls_from_env`), and
is then a Zenoh client of that router.
"""

from __future__ import annotations

import argparse
import logging
import threading

import zenoh

from hardware.node.plant import CABLE_PERIOD_S, KNEE_EXO_PERIOD_S, make_plant, parse_leg_parameters
from hardware.node.runtime import DeviceNode
from hardware.phases import choose_phases
from hardware.profiles import load_rig_profile
from hardware.protocol.keys import DEFAULT_SITE
from hardware.realtime import choose_cpu, pin_process_to_cpu, shorten_gil_switch_interval
from hardware.signals import set_on_signals
from hardware.zenoh_config import DEFAULT_ROUTER_ENDPOINT, TlsFiles, make_config, tls_from_env

__all__ = ["add_arguments", "main", "placement_args", "run", "zenoh_config"]

DEFAULT_PERIODS_S = {"pneumatic": 0.016, "knee_exo": KNEE_EXO_PERIOD_S, "cable": CABLE_PERIOD_S}


def placement_args(devices: list[tuple[str, str]]) -> list[list[str]]:
    """``--cpu`` and ``--phase-ms`` for device nodes started together on one machine.

    Parameters
    ----------
    devices : list of (kind, name)
        In start order; ``name`` unique among them (``site/device_id`` across sites).

    Returns
    -------
    list of list of str
        Each device's arguments: spread round-robin over the CPUs
        (:func:`hardware.realtime.choose_cpu`), each ticking apart from the others
        on its CPU at their kinds' default periods (:func:`hardware.phases.choose_phases`).
    """
    cpus = [choose_cpu(name, index) for index, (_, name) in enumerate(devices)]
    phases = choose_phases([(name, cpu, DEFAULT_PERIODS_S[kind]) for (kind, name), cpu in zip(devices, cpus)])
    return [["--cpu", "none" if cpu is None else str(cpu), "--phase-ms", f"{phases[name] * 1e3:.1f}"]
            for (_, name), cpu in zip(devices, cpus)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kind", required=True, choices=sorted(DEFAULT_PERIODS_S), help="device kind to simulate")
    parser.add_argument("--id", required=True, dest="device_id", help="device id, e.g. rig-1")
    parser.add_argument("--site", default=DEFAULT_SITE, help="site (clinic) name [demo]")
    parser.add_argument("--period-s", type=float, default=None, help="control period in s [pneumatic: 0.016 = T_PWM; knee_exo: 0.010; cable: 0.010]")
    parser.add_argument(
        "--connect", action="append", default=None, help=f"Zenoh endpoint of a router [{DEFAULT_ROUTER_ENDPOINT}]"
    )
    parser.add_argument(
        "--zenoh-mode", choices=("peer", "client"), default=None,
        help="peer: direct links to the session workers; client: everything through the router it connects to"
             " (a device behind its site's router) [peer; client with TLS, which allows no peer]",
    )
    parser.add_argument("--tls-ca", default=None, metavar="FILE",
                        help="root CA certificate of the router mesh (PEM) [REHAB_ZENOH_TLS_CA]")
    parser.add_argument("--tls-cert", default=None, metavar="FILE",
                        help="this device's certificate, CN device:<site>:<id> (rehab certs issue) [REHAB_ZENOH_TLS_CERT]")
    parser.add_argument("--tls-key", default=None, metavar="FILE", help="its private key [REHAB_ZENOH_TLS_KEY]")
    parser.add_argument("--profile", default="seed-002", help="rig profile (hardware/profiles) [seed-002]")
    parser.add_argument(
        "--patient",
        default="none",
        help="pneumatic: voluntary force none | constant:N | sine:N:HZ; knee_exo: swing:W[:WEAKNESS] | relaxed; cable: effort | relaxed [none]",
    )
    parser.add_argument(
        "--leg", default=None, metavar="NAME=VALUE,...",
        help="pneumatic only: the simulated patient's true 3-DOF leg in the identification set-up (seed 003),"
             " e.g. K1=210,C2=18: any of K1 K2 K3 (N m/rad), C1 C2 C3 (N m s/rad), J1 J2 J3 (kg m^2),"
             " positive; Table 3 nominal for the rest [Table 3 nominal]",
    )
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed [0]")
    parser.add_argument(
        "--cpu", default="auto",
        help="pin the node to this CPU (a session's worker on this machine joins it), 'auto' to pick one"
             " from the id, 'none' not to pin [auto]",
    )
    parser.add_argument(
        "--phase-ms", type=float, default=None,
        help="tick at n * period + this on the monotonic clock, apart from the other nodes on its CPU"
             " (hardware.phases; rehab run chooses it) [the phase it starts at]",
    )
    parser.add_argument(
        "--watchdog-ms", type=float, default=None,
        help="time without a valid command before the safe state, at most 100 ms [the kind's: pneumatic 96, knee_exo 80, cable 80]",
    )


def _cpu(value: str, name: str) -> int | None:
    if value == "none":
        return None
    if value == "auto":
        return choose_cpu(name)
    try:
        return int(value)
    except ValueError:
        raise SystemExit(f"--cpu: expected a CPU number, 'auto' or 'none', not {value!r}") from None


def zenoh_config(args: argparse.Namespace) -> zenoh.Config:
    """The node's Zenoh config from its arguments: TLS from ``--tls-*``, else the environment.

    Raises
    ------
    SystemExit
        On ``--zenoh-mode peer`` with TLS (a peer would link past the router's
        access control), or incomplete or missing TLS files.
    """
    given = (getattr(args, "tls_ca", None), getattr(args, "tls_cert", None), getattr(args, "tls_key", None))
    try:
        if any(given):
            if not given[0]:
                raise ValueError("--tls-cert and --tls-key need --tls-ca")
            tls = TlsFiles(*given)
        else:
            tls = tls_from_env()
        mode = args.zenoh_mode or ("client" if tls else "peer")
        if tls and mode != "client":
            raise ValueError("over TLS a device is a Zenoh client of its site's router (--zenoh-mode client):"
                             " a peer would link to others directly, past the router's access control")
        return make_config(mode=mode, connect=args.connect or [DEFAULT_ROUTER_ENDPOINT], tls=tls)
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(f"rehab device: {exc}") from None


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    period_s = args.period_s or DEFAULT_PERIODS_S[args.kind]
    leg = None
    if getattr(args, "leg", None) is not None:
        if args.kind != "pneumatic":
            raise SystemExit(f"--leg: the 3-DOF leg is the pneumatic rig's (identification set-up), not the {args.kind}'s")
        try:
            leg = parse_leg_parameters(args.leg)
        except ValueError as exc:
            raise SystemExit(f"--leg: {exc}") from None
    profile = load_rig_profile(args.profile)
    plant = make_plant(args.kind, period_s=period_s, profile=profile, patient=args.patient, seed=args.seed, leg=leg)
    config = zenoh_config(args)
    cpu = _cpu(args.cpu, f"{args.site}/{args.device_id}")
    if cpu is not None and not pin_process_to_cpu(cpu):
        cpu = None
    try:
        node = DeviceNode(
            plant, device_id=args.device_id, site=args.site, zenoh_config=config,
            watchdog_s=None if args.watchdog_ms is None else args.watchdog_ms * 1e-3, cpu=cpu,
            phase_s=None if args.phase_ms is None else args.phase_ms * 1e-3,
        )
    except ValueError as exc:  # a watchdog or phase out of range
        raise SystemExit(f"rehab device: {exc}") from None
    done = threading.Event()
    set_on_signals(done)
    shorten_gil_switch_interval()  # the loop thread shares the GIL with Zenoh's callbacks (commands, queries)
    node.start()
    print(f"device {args.site}/{args.device_id} ({args.kind}) running, period {period_s * 1e3:.1f} ms", flush=True)
    done.wait()
    # Closing Zenoh can wait for a router that is already gone: give the stop a
    # bounded time, then leave anyway (the plant is in its safe state first).
    stopper = threading.Thread(target=node.stop, daemon=True)
    stopper.start()
    stopper.join(timeout=3.0)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rehab device", description=__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))

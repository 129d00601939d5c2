"""``rehab stability ...``: stability boundaries, maps, gain checks and sensitivities.

A contract other checks use. ``backend/cli.py`` wires it through
``DOMAIN_COMMANDS`` (``add_arguments`` and ``run``), and it also runs on its own: ``python -m backend.stability.cli boundaries --rig seed-002 --cad 15 --json``.

Commands (all values SI; ``--set NAME=VALUE`` with NAME one of
``m c k tau Kp Kd mf cf kf T Mad``, ``k`` overriding the stiffness that is
otherwise computed from the profile's pressure level at ``--x``):

``boundaries --rig R [--set ...] --cad C [--json]``
    ``{"cad", "kad_boundaries" (sorted), "stable_above_last", "params", ...}``
``map --rig R --kad LO:HI:N --cad LO:HI:N [--set ...] [--json]``
    ``{"kad", "cad", "spectral_radius" (one row per cad), "params"}``
``check --rig R --kad K --cad C [--mad M] [--leg mf,cf,kf] [--leg-std ...] [--stroke LO:HI] [--json]``
    the :class:`~backend.stability.enforcement.GainCheck` as JSON
``sensitivity --rig R [--cad C] [--set ...] [--json]``
    Table 2 as rows

Exit status: 0 on success, 2 on bad input (message on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from backend.cli_args import CliError, parse_overrides
from backend.stability.enforcement import check_gains
from backend.stability.regions import (
    OVERRIDE_FIELDS,
    boundary_curves,
    rig_parameters,
    sensitivity_table,
    short_parameters,
    spectral_radius_map,
)
from hardware.profiles import available_rig_profiles, load_rig_profile

__all__ = ["add_arguments", "run", "main", "MAX_MAP_POINTS"]

#: Largest map the CLI (and the API) computes.
MAX_MAP_POINTS = 1_000_000


def _overrides(items: list[str] | None) -> dict[str, float]:
    return parse_overrides(items, OVERRIDE_FIELDS)


def _range(text: str, option: str) -> tuple[float, float, int]:
    parts = text.split(":")
    if len(parts) != 3:
        raise CliError(f"{option} expects LO:HI:N, got {text!r}")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise CliError(f"{option} expects numbers LO:HI:N, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi < lo or n < 1:
        raise CliError(f"{option}: need finite 0 <= LO <= HI and N >= 1, got {text!r}")
    if n > 1 and hi == lo:
        raise CliError(f"{option}: HI must exceed LO when N > 1")
    return lo, hi, n


def _triple(text: str | None, option: str) -> dict[str, float] | None:
    if text is None:
        return None
    try:
        m, c, k = (float(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"{option} expects MASS,DAMPING,STIFFNESS (kg, N s/m, N/m), got {text!r}") from None
    return {"mass_kg": m, "damping_N_s_per_m": c, "stiffness_N_per_m": k}


def _profile(name: str) -> dict[str, Any]:
    try:
        return load_rig_profile(name)
    except (ValueError, FileNotFoundError) as exc:
        raise CliError(str(exc)) from None


def _emit(payload: dict[str, Any], as_json: bool, text: str) -> None:
    if as_json:
        print(json.dumps(payload, allow_nan=False))
    else:
        print(text)


def _cmd_boundaries(args: argparse.Namespace) -> int:
    profile = _profile(args.rig)
    params = rig_parameters(profile, _overrides(args.set), x_m=args.x)
    if not (0 < args.kad_min < args.kad_max):
        raise CliError("need 0 < --kad-min < --kad-max")
    if not math.isfinite(args.cad) or args.cad < 0:
        raise CliError("--cad must be a finite number >= 0")
    found = boundary_curves(
        params, args.cad, K_ad_min_N_per_m=args.kad_min, K_ad_max_N_per_m=args.kad_max, n_grid=args.n_grid
    )[0]
    if found:
        stable_above_last = found[-1].becomes_stable
    else:
        # No crossing: the whole sweep has the verdict of its first point.
        stable_above_last = bool(spectral_radius_map(params, args.kad_min, args.cad, rtol=1e-9) < 1.0)
    payload = {
        "cad": args.cad,
        "kad_boundaries": sorted(b.K_ad_N_per_m for b in found),
        "stable_above_last": bool(stable_above_last),
        "params": short_parameters(params),
        "boundaries": [
            {"kad": b.K_ad_N_per_m, "pole_kind": b.pole_kind, "becomes_stable": b.becomes_stable} for b in found
        ],
        "kad_range": [args.kad_min, args.kad_max],
        "rig": args.rig,
    }
    lines = [f"rig {args.rig}, C_ad = {args.cad:g} N s/m, K_ad swept {args.kad_min:g}..{args.kad_max:g} N/m"]
    for b in found:
        lines.append(
            f"  K_ad = {b.K_ad_N_per_m:.6g} N/m  ({b.pole_kind} pole; {'stable' if b.becomes_stable else 'unstable'} above)"
        )
    if not found:
        lines.append(f"  no boundary: {'stable' if stable_above_last else 'unstable'} over the whole sweep")
    _emit(payload, args.json, "\n".join(lines))
    return 0


def _axis(lo: float, hi: float, n: int, scale: str, option: str) -> np.ndarray:
    if n == 1:
        return np.array([lo])
    if scale == "log":
        if lo <= 0:
            raise CliError(f"{option}: a log axis needs LO > 0 (or use --kad-scale linear)")
        return np.geomspace(lo, hi, n)
    return np.linspace(lo, hi, n)


def _cmd_map(args: argparse.Namespace) -> int:
    profile = _profile(args.rig)
    params = rig_parameters(profile, _overrides(args.set), x_m=args.x)
    klo, khi, kn = _range(args.kad, "--kad")
    clo, chi, cn = _range(args.cad, "--cad")
    if kn * cn > MAX_MAP_POINTS:
        raise CliError(f"grid of {kn} x {cn} = {kn * cn} points exceeds the limit of {MAX_MAP_POINTS}")
    kad = _axis(klo, khi, kn, args.kad_scale, "--kad")
    cad = np.linspace(clo, chi, cn) if cn > 1 else np.array([clo])
    if params.M_ad_kg == 0 and kad[0] == 0 and cad[0] == 0:
        raise CliError("the grid contains K_ad = C_ad = 0 with M_ad = 0 (no admittance at all)")
    rho = spectral_radius_map(params, kad[None, :], cad[:, None], rtol=args.rtol)
    payload = {
        "kad": kad.tolist(),
        "cad": cad.tolist(),
        "spectral_radius": rho.tolist(),
        "params": short_parameters(params),
        "rig": args.rig,
    }
    stable = int(np.count_nonzero(rho < 1.0))
    text = (
        f"rig {args.rig}: {cn} x {kn} map, spectral radius {rho.min():.4f}..{rho.max():.4f}, "
        f"{stable} of {rho.size} points stable"
    )
    _emit(payload, args.json, text)
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    profile = _profile(args.rig)
    overrides = _overrides(args.set)
    params = rig_parameters(profile, overrides)
    stroke = None
    if args.stroke is not None:
        try:
            lo, hi = (float(v) for v in args.stroke.split(":"))
        except ValueError:
            raise CliError(f"--stroke expects LO:HI in m, got {args.stroke!r}") from None
        stroke = (lo, hi)
    result = check_gains(
        rig=params,
        leg=_triple(args.leg, "--leg"),
        leg_std=_triple(args.leg_std, "--leg-std"),
        stroke_range_m=stroke,
        K_ad=args.kad,
        C_ad=args.cad,
        M_ad=args.mad,
        max_spectral_radius=args.max_spectral_radius,
        stiffness_fixed="k" in overrides,
    )
    _emit(result.as_dict(), args.json, ("OK: " if result.ok else "REJECTED: ") + result.reason)
    return 0


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    profile = _profile(args.rig)
    params = rig_parameters(profile, _overrides(args.set), x_m=args.x)
    rows = sensitivity_table(params, args.cad, step_rel=args.step)
    lines = [f"{'param':>6} {'B1 elast.':>10} {'B2 elast.':>10} {'width':>8}  computed (B1/B2/range)     Table 2"]
    for r in rows:
        paper = "/".join(r["table2"]) if r["table2"] else "-"
        mark = "" if r["agrees_with_table2"] is None else ("  ok" if r["agrees_with_table2"] else "  DIFFERS")
        lines.append(
            f"{r['parameter']:>6} {r['elasticity_boundary_1']:>+10.4f} {r['elasticity_boundary_2']:>+10.4f} "
            f"{r['elasticity_width']:>+8.4f}  {r['direction_boundary_1']}/{r['direction_boundary_2']}/{r['direction_width']:<12} "
            f"{paper}{mark}"
        )
    _emit({"cad": args.cad, "step_rel": args.step, "rows": rows, "params": short_parameters(params)}, args.json, "\n".join(lines))
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``stability`` sub-commands to ``parser`` (e.g. ``rehab stability``)."""
    sub = parser.add_subparsers(dest="stability_command", required=True, metavar="{boundaries,map,check,sensitivity}")

    def common(p: argparse.ArgumentParser, x: bool = True) -> None:
        p.add_argument("--rig", default="seed-002", help=f"rig profile (have: {', '.join(available_rig_profiles())})")
        p.add_argument(
            "--set", action="append", metavar="NAME=VALUE",
            help=f"override a parameter (SI units); NAME one of: {' '.join(OVERRIDE_FIELDS)}",
        )
        if x:
            p.add_argument("--x", type=float, default=0.0, help="piston position for k from the pressures [m] (default 0)")
        p.add_argument("--json", action="store_true", help="print JSON")

    b = sub.add_parser("boundaries", help="K_ad where the loop changes stability, at one C_ad")
    common(b)
    b.add_argument("--cad", type=float, required=True, help="admittance damping C_ad [N s/m]")
    b.add_argument("--kad-min", type=float, default=1.0, help="sweep start [N/m] (default 1)")
    b.add_argument("--kad-max", type=float, default=1e6, help="sweep end [N/m] (default 1e6)")
    b.add_argument("--n-grid", type=int, default=2000, help="log-spaced sweep points (default 2000)")
    b.set_defaults(handler=_cmd_boundaries)

    m = sub.add_parser("map", help="spectral radius on a (K_ad, C_ad) grid")
    common(m)
    m.add_argument("--kad", required=True, metavar="LO:HI:N", help="K_ad axis [N/m] (log spaced by default)")
    m.add_argument("--cad", required=True, metavar="LO:HI:N", help="C_ad axis [N s/m] (linear)")
    m.add_argument("--kad-scale", choices=("log", "linear"), default="log")
    m.add_argument("--rtol", type=float, default=1e-5, help="relative accuracy of the radius (default 1e-5)")
    m.set_defaults(handler=_cmd_map)

    c = sub.add_parser("check", help="check gains against the robust stability region")
    common(c, x=False)
    c.add_argument("--kad", type=float, required=True, help="K_ad [N/m]")
    c.add_argument("--cad", type=float, required=True, help="C_ad [N s/m]")
    c.add_argument("--mad", type=float, default=0.0, help="M_ad [kg] (default 0)")
    c.add_argument("--leg", metavar="MF,CF,KF", help="identified leg impedance (kg, N s/m, N/m)")
    c.add_argument("--leg-std", metavar="MF,CF,KF", help="its standard errors")
    c.add_argument("--stroke", metavar="LO:HI", help="planned piston range [m]; write --stroke=-0.05:0.05 for a negative LO")
    c.add_argument("--max-spectral-radius", type=float, default=0.98)
    c.set_defaults(handler=_cmd_check)

    s = sub.add_parser("sensitivity", help="how each boundary moves with each parameter (Table 2)")
    common(s)
    s.add_argument("--cad", type=float, default=15.0, help="C_ad [N s/m] (default 15)")
    s.add_argument("--step", type=float, default=0.1, help="relative parameter step (default 0.1)")
    s.set_defaults(handler=_cmd_sensitivity)


def run(args: argparse.Namespace) -> int:
    """Run the parsed ``stability`` command; 0 on success, 2 on bad input."""
    try:
        return args.handler(args)
    except (CliError, ValueError) as exc:
        print(f"rehab stability: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m backend.stability.cli``."""
    parser = argparse.ArgumentParser(prog="rehab stability", description="Stability regions of admittance gains")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())

"""``calib phase``: where steady sliding loses stability -- the Hopf point and critical
velocities of models I, II; the critical stiffness and the period at it of a dry law."""

from __future__ import annotations

import argparse

from calib.commands.options import add_parameter_options, law_choices

SUMMARY = "stability of steady sliding: V_H, V_c and k_max (models I, II); k_c (dry laws)"
DESCRIPTION = """\
Models I and II: transition velocities between stick slip and steady sliding at each
stiffness k.

V_c(down) (lowering V, perturbed steady sliding starts to grow) is the Hopf point
V_H of the linearised dynamics. V_c(up) (raising V, the block no longer resticks)
is the last velocity with a stable stick-slip cycle: model I has none above V_H
(no hysteresis); model II keeps one above V_H (hysteresis, subcritical Hopf).
At k >= k_max there is no Hopf point: steady sliding is stable at every V, there
is no stick slip, and the answer (JSON: "stable_at_all_velocities": true) is
immediate.

  --method fast   V_c(down) = V_H exactly; V_c(up) on the stick-to-stick return map
                  to a stated tolerance (default 5e-5 in dimensionless V).
  --method ramp   the paper's protocol: steps of 0.001 in dimensionless V with a
                  dwell of 400 dimensionless time units, state carried over.

Columns: k; V_H (Hopf point); Vc_up, Vc_down; period (of the small oscillations
at the Hopf point, s); a1, the first Lyapunov coefficient of the Hopf
bifurcation (dimensionless, in the paper's normal-form coordinates (w, z) of
eqs. A4-A8, r' = r (gamma + a1 r^2)): a1 > 0 means subcritical (an unstable
cycle surrounds the stable steady state just above V_H, hence hysteresis),
a1 < 0 supercritical. Model II's is (3 alpha~/8)(1 + 1/tau~), positive always
(the paper's printed (alpha~/8)(3/tau~ - 1) has a sign error); model I's is 0
at leading order. Bare numbers are SI (a note on stderr says which unit).

Dry rate-and-state laws (aging, slip, prz, nagata): the critical stiffness k_c over the
normal stress (steady sliding at v is stable for k > k_c; Rice & Ruina 1983, with
radiation damping --eta and mass --mass) and the period of the oscillation at k_c, at
each sliding velocity --v (default v0). With --k, also the leading eigenvalue of the
linearisation at that stiffness: growth rate and period of small oscillations.

examples:
  calib phase --model II --k "3.5 kN/m,35 kN/m" --json
  calib phase --model aging --a 0.005 --b 0.01 --Dc "10 um" --v "1 um/s,100 um/s"
  calib phase --model aging --a 0.012 --b 0.0185,0.0088 --Dc "5 um,50 um" --k "1e-3 1/um"
"""


def _laws() -> list[str]:
    return law_choices("critical_velocity") + law_choices("friction_record")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=_laws(), default="II", help="friction law")
    parser.add_argument(
        "--k",
        action="append",
        metavar="K[,K...]",
        help="stiffness(es), e.g. '3.5 kN/m' or '700,3500' (N/m; required for models I, II); "
        "for a dry law the stiffness over normal stress, e.g. '1e-3 1/um'; may be repeated",
    )
    parser.add_argument(
        "--v",
        action="append",
        metavar="V[,V...]",
        help="dry laws: sliding velocities, e.g. '1 um/s,10 um/s' (default v0)",
    )
    add_parameter_options(parser, laws=_laws(), skip=("k",))
    parser.add_argument("--method", choices=["fast", "ramp"], default="fast")
    parser.add_argument("--json", action="store_true", help="print JSON (SI units)")


def run(args: argparse.Namespace) -> int:
    from calib.laws import HealingMeltingLaw, RateStateLaw, get_law

    law = get_law(args.model)
    runners = {HealingMeltingLaw: _run_healing_melting, RateStateLaw: _run_rate_state}
    for family, runner in runners.items():
        if isinstance(law, family):
            return runner(args)
    from calib.errors import InputError

    raise InputError(f"calib phase cannot analyse law {law.key} (family {law.family!r})")


def _run_healing_melting(args: argparse.Namespace) -> int:
    import json

    from calib.analysis.phase import phase_point
    from calib.commands.options import parameters_from_args, parse_stiffnesses
    from calib.errors import InputError
    from calib.laws import get_law

    if args.v:
        raise InputError("--v: not an option for models I and II (give --k)")
    if getattr(args, "param_mass", None) is not None:
        raise InputError("--mass: calib phase analyses models I and II in the overdamped limit")
    if not args.k:
        raise InputError("--k: give at least one stiffness, e.g. --k '3.5 kN/m'")
    params = parameters_from_args(args, get_law(args.model))
    ks = parse_stiffnesses(args.k)
    points = [phase_point(args.model, params, k, method=args.method) for k in ks]
    if args.json:
        payload = [p.as_dict() for p in points]
        print(json.dumps(payload[0] if len(payload) == 1 else payload, indent=2))
        return 0
    print(
        f"model {args.model}: tau = {params.tau:g} s, 1/alpha = {1e6 / params.alpha:g} um, "
        f"load = {params.load:g} N, beta = {params.beta:g} N*s/m, "
        f"theta in [{params.theta_m:g}, {params.theta_M:g}]; method {args.method}"
    )
    header = (
        f"{'k [N/m]':>12} {'V_H [um/s]':>11} {'Vc_up [um/s]':>13} {'Vc_down [um/s]':>15} "
        f"{'period [s]':>11} {'a1':>9}"
    )
    print(header)
    for p in points:
        if p.stable_at_all_velocities:
            print(f"{p.k:12.5g}   -- steady sliding stable at every V (k >= k_max) --")
            continue
        print(
            f"{p.k:12.5g} {p.V_H * 1e6:11.5g} {p.Vc_up * 1e6:13.5g} {p.Vc_down * 1e6:15.5g} "
            f"{p.hopf_period:11.4g} {p.a1:9.4g}"
        )
    tol = points[0].tolerance * 1e6
    print(f"k_max = {points[0].k_max:.5g} N/m; tolerance of V_c(up): {tol:.2g} um/s")
    for p in points:
        if p.stable_at_all_velocities:
            print(p.message)
    return 0


def _quantities(texts, quantity: str, option: str) -> list[float]:
    from calib.errors import InputError
    from calib.units import parse_quantity

    out = []
    for text in texts or ():
        for part in text.split(","):
            if part.strip():
                value = parse_quantity(part, quantity, name=option)
                if not value > 0:
                    raise InputError(f"{option}: must be positive, got {part.strip()!r}")
                out.append(value)
    return out


def _run_rate_state(args: argparse.Namespace) -> int:
    import json
    import math

    from calib.analysis.rate_state import stability_boundary
    from calib.commands.options import law_from_args, parameter_values

    law = law_from_args(args)
    values = parameter_values(args, law)
    ks = _quantities(args.k, law.spec("k").quantity, "--k")
    params = law.parameter_set(values | {"k": ks[0] if ks else 1.0})
    velocities = _quantities(args.v, "velocity", "--v") or [params["v0"]]
    boundary = stability_boundary(law, params, velocities)
    rows = []
    for v, kc, period in zip(
        boundary.velocities, boundary.critical_stiffness, boundary.period, strict=True
    ):
        row = {"v": float(v), "k_c": float(kc), "period_at_k_c": float(period)}
        if ks:
            row["at_k"] = []
            for k in ks:
                lead = law.stability_eigenvalues(params, float(v), k)[0]
                row["at_k"].append(
                    {
                        "k": k,
                        "stable": bool(lead.real < 0),
                        "growth_rate": float(lead.real),
                        "period": 2 * math.pi / abs(lead.imag) if lead.imag else math.nan,
                    }
                )
        rows.append(row)
    if args.json:
        payload = {"law": law.key, "values": dict(params), "points": rows}
        if not ks:
            payload["values"].pop("k")
        print(json.dumps(payload, indent=2))
        return 0
    shown = ", ".join(f"{s.name} = {params[s.name]:g}" for s in law.specs if s.name != "k")
    print(f"law {law.key}: {shown} (SI)")
    print(f"{'v [um/s]':>12} {'k_c [1/um]':>12} {'period at k_c [s]':>18}")
    for row in rows:
        print(f"{row['v'] * 1e6:12.5g} {row['k_c'] * 1e-6:12.5g} {row['period_at_k_c']:18.5g}")
        for at in row.get("at_k", ()):
            verdict = "stable" if at["stable"] else "unstable"
            period = (
                f"period {at['period']:.5g} s"
                if math.isfinite(at["period"])
                else "no oscillation (real eigenvalue)"
            )
            print(
                f"{'':12} at k = {at['k'] * 1e-6:.5g} 1/um: {verdict}, growth rate "
                f"{at['growth_rate']:.4g} 1/s, {period}"
            )
    if any(row["k_c"] == 0 for row in rows):
        print("(k_c = 0: steady sliding is stable at every stiffness at that velocity)")
    return 0

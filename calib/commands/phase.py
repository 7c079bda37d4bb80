"""``calib phase``: Hopf point and critical velocities at given stiffnesses."""

from __future__ import annotations

import argparse

from calib.commands.options import add_parameter_options, law_choices

SUMMARY = "Hopf point, V_c(up), V_c(down) and k_max of model I or II at given stiffnesses"
DESCRIPTION = """\
Transition velocities between stick slip and steady sliding at each stiffness k.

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

example:  calib phase --model II --k "3.5 kN/m,35 kN/m" --json
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", choices=law_choices("critical_velocity"), default="II", help="friction law"
    )
    parser.add_argument(
        "--k",
        action="append",
        required=True,
        metavar="K[,K...]",
        help="stiffness(es), e.g. '3.5 kN/m' or '700,3500' (N/m); may be repeated",
    )
    add_parameter_options(parser, laws=law_choices("critical_velocity"), skip=("mass",))
    parser.add_argument("--method", choices=["fast", "ramp"], default="fast")
    parser.add_argument("--json", action="store_true", help="print JSON (SI units)")


def run(args: argparse.Namespace) -> int:
    import json

    from calib.analysis.phase import phase_point
    from calib.commands.options import parameters_from_args, parse_stiffnesses
    from calib.laws import get_law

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

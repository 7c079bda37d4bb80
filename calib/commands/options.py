"""Shared command-line options: physical parameters with units."""

from __future__ import annotations

import argparse

#: option name -> (FrictionParameters field, quantity kind, help)
PARAMETER_OPTIONS = {
    "--tau": ("tau", "time", "healing time tau (default 2 s)"),
    "--alpha": ("alpha", "inverse_length", "inverse melting length alpha (default 1 1/um)"),
    "--load": ("load", "force", "load sigma (default 100 mN)"),
    "--beta": ("beta", "viscous", "viscous coefficient beta (default 6e4 N*s/m)"),
    "--theta-m": ("theta_m", "dimensionless", "lower state bound theta_m (default 0)"),
    "--theta-max": ("theta_M", "dimensionless", "upper state bound theta_M (default 1)"),
    "--mass": ("mass", "mass", "block mass M (default 0: overdamped)"),
}


def add_parameter_options(parser: argparse.ArgumentParser, *, mass: bool = False) -> None:
    group = parser.add_argument_group(
        "model parameters (SI numbers or quantities with units; defaults: the paper's)"
    )
    for flag, (_, _, text) in PARAMETER_OPTIONS.items():
        if flag == "--mass" and not mass:
            continue
        group.add_argument(flag, metavar="Q", help=text)


def parameters_from_args(args: argparse.Namespace):
    """FrictionParameters from the options (unset ones keep the paper's values)."""
    from calib.models import PAPER_PARAMETERS
    from calib.units import parse_quantity

    changes = {}
    for flag, (field, quantity, _) in PARAMETER_OPTIONS.items():
        value = getattr(args, flag[2:].replace("-", "_"), None)
        if value is not None:
            changes[field] = parse_quantity(value, quantity, name=flag)
    return PAPER_PARAMETERS.replace(**changes)


def parse_stiffnesses(values: list[str]) -> list[float]:
    """'3.5 kN/m,35 kN/m' (or repeated options) -> [3500.0, 35000.0] in N/m."""
    from calib.errors import InputError
    from calib.units import parse_quantity

    out = []
    for value in values:
        for part in value.split(","):
            if part.strip():
                k = parse_quantity(part, "stiffness", name="--k")
                if not k > 0:
                    raise InputError(f"--k: stiffness must be positive, got {part.strip()!r}")
                out.append(k)
    if not out:
        raise InputError("--k: give at least one stiffness")
    return out

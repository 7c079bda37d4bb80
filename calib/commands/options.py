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


def is_bare_number(text) -> bool:
    """Whether an option value is a number without a unit (``"3000"``, ``"-2e3"``)."""
    import re

    return re.fullmatch(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*", str(text)) is not None


def note_si(name: str, text: str, quantity: str) -> None:
    """Say on stderr that a bare number was taken in SI units (one line, as the files warn)."""
    import sys

    from calib.units import SI_UNITS

    si = SI_UNITS[quantity]
    if si:
        print(
            f"calib: note: {name} {text.strip()} has no unit; taken as SI ({si})", file=sys.stderr
        )


def parse_option_quantity(text, quantity: str, name: str) -> float:
    """An option's quantity in SI: ``"3.5 kN/m"``, or a bare number taken as SI (with a
    note on stderr naming the unit assumed)."""
    from calib.units import parse_quantity

    value = parse_quantity(text, quantity, name=name)
    if is_bare_number(text):
        note_si(name, str(text), quantity)
    return value


def parse_quantity_list(values, quantity: str, name: str) -> list[float]:
    """Comma-separated quantities (or repeated options) in SI. Items must all have units
    or all be bare numbers (SI, noted on stderr): in ``"3,5 kN/m"`` the bare ``3`` is
    an error, not 3 N/m next to 5 kN/m."""
    from calib.errors import InputError
    from calib.units import parse_quantity

    parts = [p.strip() for value in values for p in str(value).split(",") if p.strip()]
    if not parts:
        raise InputError(f"{name}: give at least one value")
    bare = [p for p in parts if is_bare_number(p)]
    if bare and len(bare) < len(parts):
        with_unit = next(p for p in parts if not is_bare_number(p))
        unit = with_unit.split(None, 1)[1] if len(with_unit.split(None, 1)) > 1 else ""
        joined = ",".join(parts)
        hint = ""
        if len(parts) == 2 and bare[0] == parts[0] and bare[0].isdigit():
            number = with_unit.split(None, 1)[0]
            if number.isdigit():
                hint = (
                    f" (or did you mean {bare[0]}.{number} {unit}? the decimal mark is '.', "
                    "and ',' separates items)"
                )
        raise InputError(
            f"{name} {joined!r}: item {bare[0]!r} has no unit while {with_unit!r} has one; "
            f"give every item its unit, e.g. '"
            + ",".join(f"{p} {unit}" if p in bare else p for p in parts)
            + "'"
            + hint
        )
    out = [parse_quantity(p, quantity, name=name) for p in parts]
    if bare:
        note_si(name, ",".join(parts), quantity)
    return out


def parameters_from_args(args: argparse.Namespace):
    """FrictionParameters from the options (unset ones keep the paper's values)."""
    from calib.models import PAPER_PARAMETERS

    changes = {}
    for flag, (field, quantity, _) in PARAMETER_OPTIONS.items():
        value = getattr(args, flag[2:].replace("-", "_"), None)
        if value is not None:
            changes[field] = parse_option_quantity(value, quantity, flag)
    return PAPER_PARAMETERS.replace(**changes)


def parse_stiffnesses(values: list[str]) -> list[float]:
    """'3.5 kN/m,35 kN/m' (or repeated options) -> [3500.0, 35000.0] in N/m.

    Bare numbers are N/m (noted on stderr); a list that mixes bare numbers and items
    with units is an error.
    """
    from calib.errors import InputError

    out = parse_quantity_list(values, "stiffness", "--k")
    for value, k in zip(
        [p.strip() for v in values for p in str(v).split(",") if p.strip()], out, strict=True
    ):
        if not k > 0:
            raise InputError(f"--k: stiffness must be positive, got {value!r}")
    return out


COLUMNS_HELP = (
    "which column holds which field, for files whose column names calib does not know: "
    "FIELD=COLUMN[,...], the column by name or as #N (its position), optionally with a "
    "unit that may start with a scale, e.g. 't=Time,disp=LVDT[mm],mu=Friction' or "
    "'disp=ch2[0.25 um]'. Fields: t, disp, vel, mu, tau (shear stress), sigma_n, "
    "thickness, or a column of calib's tables (k, Vc, Vc_err, stop_time, spike, ...)"
)


def add_columns_option(parser: argparse.ArgumentParser) -> None:
    """``--columns MAP`` (may be repeated) and ``--format NAME`` for commands that read files."""
    parser.add_argument("--columns", action="append", metavar="MAP", help=COLUMNS_HELP)
    parser.add_argument(
        "--format",
        metavar="NAME",
        help="read the files as this format (calib-csv, delimited, xlook) instead of the "
        "one recognised",
    )


def parse_columns_option(values) -> dict | None:
    """The ``--columns`` values (a string or a list of them, as argparse gives) as a
    mapping field -> :class:`calib.io.ColumnRef`, or None when not given.

    Raises
    ------
    InputError
        Listing every entry that cannot be read.
    """
    from calib.io.columns import parse_column_mapping

    if values is None:
        return None
    if isinstance(values, str):
        values = [values]
    out: dict = {}
    for value in values:
        for field, ref in parse_column_mapping(value, name="--columns").items():
            if field in out:
                from calib.errors import InputError

                raise InputError(f"--columns: field {field!r} is mapped twice")
            out[field] = ref
    return out or None

"""Units at the edges: parse user quantities into SI floats with pint.

Everything inside calib is SI (N, m, s, N/m, N*s/m, 1/m, K). This module is the
only place that knows about unit strings. pint parses unit expressions with its
own tokenizer; nothing is passed to :func:`eval`.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

from calib.errors import InputError

#: canonical SI unit of each physical quantity calib reads
SI_UNITS = {
    "force": "N",
    "stiffness": "N/m",
    "velocity": "m/s",
    "time": "s",
    "length": "m",
    "inverse_length": "1/m",
    "viscous": "N*s/m",
    "temperature": "K",
    "dimensionless": "",
    "mass": "kg",
    "pressure": "Pa",
    "pressure_per_length": "Pa/m",
    # dry rate-and-state laws: radiation damping and mass, each per unit normal load
    "damping": "s/m",
    "inertia": "s^2/m",
}

#: unit spellings of lab exports that pint does not know, and what they mean
UNIT_ALIASES = {
    "mic": "um",
    "mics": "um",
    "micron": "um",
    "microns": "um",
    "micrometers": "um",
    "mic/s": "um/s",
    "mic/sec": "um/s",
    "microns/s": "um/s",
    "microns/sec": "um/s",
}
#: unit texts that mean "a pure number" (xlook writes '.', spreadsheets '-' or 'none')
DIMENSIONLESS_WORDS = frozenset({"", "1", "-", ".", "none", "unitless", "dimensionless", "n/a"})

_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER_RE = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")
_PLUSMINUS_RE = re.compile(r"\s*(?:\+-|\+/-|±)\s*")
# Units go to pint only if they are a plain product of unit names with small integer
# powers: pint evaluates numbers inside unit expressions, and "10**10**10" would hang.
_UNIT_TERM = r"[A-Za-zµμ°Ω%_]+(?:\s*(?:\^|\*\*)\s*[+-]?[0-9]{1,2})?"
_SAFE_UNIT_RE = re.compile(rf"(?:1\s*/\s*)?{_UNIT_TERM}(?:\s*[*/.·]?\s*{_UNIT_TERM})*|1|-|\.|n/a|")


def unsafe_unit_reason(unit_text: str) -> str | None:
    """Why ``unit_text`` is refused before it reaches pint, or None if it is a plain unit."""
    text = unit_text.strip()
    depth = 0
    for ch in text:
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth < 0:
            break
    if len(text) > 40:
        return f"unit {unit_text[:40]!r}... is too long (at most 40 characters)"
    if depth != 0 or not _SAFE_UNIT_RE.fullmatch(text.replace("(", " ").replace(")", " ").strip()):
        return (
            f"unknown or malformed unit {unit_text!r} (expected unit names with small integer "
            "powers, e.g. 'kN/m', 'um/s', 'N*s/m', 'm^2')"
        )
    return None


@lru_cache(maxsize=1)
def registry():
    """The shared pint registry (created on first use: importing pint takes ~0.3 s)."""
    import pint

    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    # "um" is already micrometre in pint; "u" as micro prefix is also accepted.
    return ureg


@lru_cache(maxsize=512)
def _unit(unit_text: str):
    ureg = registry()
    text = unit_text.strip()
    if text.lower() in DIMENSIONLESS_WORDS:
        return ureg.dimensionless
    return ureg.parse_units(UNIT_ALIASES.get(text.lower(), text))


def unit_factor(unit_text: str, quantity: str) -> tuple[float, float]:
    """Scale and offset that take a number in ``unit_text`` to SI for ``quantity``.

    Parameters
    ----------
    unit_text : str
        A unit expression such as ``"kN/m"``, ``"um/s"`` or ``"degC"``.
    quantity : str
        A key of :data:`SI_UNITS` naming what the number measures.

    Returns
    -------
    (scale, offset) : tuple of float
        ``si = scale * value + offset`` (offset is non-zero only for temperatures).

    Raises
    ------
    InputError
        If the unit is unknown, malformed, or of the wrong dimension.
    """
    import pint

    target = SI_UNITS[quantity]
    reason = unsafe_unit_reason(unit_text)
    if reason:
        raise InputError(reason)
    try:
        unit = _unit(unit_text)
    except (pint.errors.PintError, AttributeError, TypeError, ValueError, SyntaxError) as exc:
        raise InputError(f"unknown or malformed unit {unit_text!r} ({exc})") from None
    ureg = registry()
    target_unit = ureg.dimensionless if target == "" else ureg.parse_units(target)
    if unit.dimensionality != target_unit.dimensionality:
        raise InputError(
            f"unit {unit_text!r} is not a unit of {quantity.replace('_', ' ')} "
            f"(expected something convertible to {target or 'a pure number'})"
        )
    q0 = ureg.Quantity(0.0, unit).to(target_unit).magnitude
    q1 = ureg.Quantity(1.0, unit).to(target_unit).magnitude
    return float(q1 - q0), float(q0)


def parse_quantity(text: str | float | int, quantity: str, *, name: str = "value") -> float:
    """Parse ``"3.5 kN/m"`` (or a bare SI number) into an SI float.

    Parameters
    ----------
    text : str or float
        A number (taken as SI) or ``"<number> <unit>"``.
    quantity : str
        A key of :data:`SI_UNITS`.
    name : str
        What the value is, for error messages.

    Raises
    ------
    InputError
        Naming ``name``, the text given and what was expected.
    """
    if isinstance(text, bool):
        raise InputError(f"{name}: expected a number, got {text!r}")
    if isinstance(text, int | float):
        value = float(text)
        if not math.isfinite(value):
            raise InputError(f"{name}: {text!r} is not a finite number")
        return value
    m = _NUMBER_RE.match(str(text))
    if not m:
        raise InputError(
            f"{name}: cannot read {text!r} as a quantity (expected e.g. '3.5 kN/m' or '3500')"
        )
    number, unit_text = m.groups()
    value = float(number)
    if not unit_text:
        return value
    # "0.005/um": so much per micrometre, the unit 1/um
    per = unit_text.startswith("/") and len(unit_text) > 1
    try:
        scale, offset = unit_factor("1" + unit_text if per else unit_text, quantity)
    except InputError as exc:
        message = str(exc).replace(repr("1" + unit_text), repr(unit_text)) if per else exc
        raise InputError(f"{name}: {message}") from None
    return scale * value + offset


def parse_value_with_error(
    text: str, quantity: str, *, name: str = "value"
) -> tuple[float, float | None]:
    """Parse ``"100 mN"`` or ``"100 +- 5 mN"`` (also ``±``, ``+/-``) into SI (value, error).

    The unit, written once at the end, applies to both numbers; ``"(100 +- 5) mN"`` is
    accepted too. The error is ``None`` when none is given and must be >= 0.
    """
    raw = str(text).strip()
    parts = _PLUSMINUS_RE.split(raw)
    if len(parts) == 1:
        return parse_quantity(raw, quantity, name=name), None
    if len(parts) != 2:
        raise InputError(f"{name}: cannot read {text!r} (more than one '+-')")
    left, right = (p.strip() for p in parts)
    if left.startswith("(") and ")" in right:
        left = left[1:]
        err_text, _, unit_text = right.partition(")")
        err_text, unit_text = err_text.strip(), unit_text.strip()
    else:
        m = _NUMBER_RE.match(right)
        if not m:
            raise InputError(f"{name}: cannot read the error in {text!r}")
        err_text, unit_text = m.groups()
    m_left = _NUMBER_RE.match(left)
    if not m_left or m_left.group(2):
        raise InputError(
            f"{name}: cannot read {text!r}; write the unit once at the end, e.g. '100 +- 5 mN'"
        )
    value = parse_quantity(f"{m_left.group(1)} {unit_text}", quantity, name=name)
    if quantity == "temperature" and unit_text:
        scale, _ = unit_factor(unit_text, quantity)
        error = scale * float(err_text)
    else:
        error = parse_quantity(f"{err_text} {unit_text}", quantity, name=name)
    if not error >= 0:
        raise InputError(f"{name}: the error in {text!r} must be >= 0")
    return value, error


def format_quantity(value: float, unit: str, digits: int = 4) -> str:
    """``format_quantity(3.5e3, 'kN/m')`` -> ``'3.5 kN/m'`` (value given in SI)."""
    for quantity, si in SI_UNITS.items():
        try:
            scale, offset = unit_factor(unit, quantity)
        except InputError:
            continue
        del si
        return f"{(value - offset) / scale:.{digits}g} {unit}"
    raise InputError(f"unknown unit {unit!r}")


def scaled_unit_factor(unit_text: str, quantity: str) -> tuple[float, float]:
    """Like :func:`unit_factor`, but the unit may start with a number: ``"0.25 um"`` (one
    count of a raw channel is 0.25 um) gives scale 2.5e-7 for ``"length"``."""
    m = re.fullmatch(rf"\s*({_NUMBER})\s*(.*?)\s*", unit_text)
    if m is None:
        return unit_factor(unit_text, quantity)
    number = float(m.group(1))
    if not (math.isfinite(number) and number != 0):
        raise InputError(f"unit {unit_text!r}: the scale {m.group(1)} must be a non-zero number")
    scale, offset = unit_factor(m.group(2), quantity)
    if offset:
        raise InputError(f"unit {unit_text!r}: a scale cannot go with an offset unit")
    return scale * number, 0.0


def is_relative_unit(unit_text: str) -> bool:
    """Whether ``unit_text`` is written and dimensionless (``%``, ``1``, ``ppm``): on an
    error column it makes the error relative to the value."""
    text = unit_text.strip()
    if not text:
        return False
    try:
        unit_factor(text, "dimensionless")
    except InputError:
        return False
    return True

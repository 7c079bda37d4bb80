"""Unit parsing at the edges (pint)."""

from __future__ import annotations

import pytest

from calib.errors import InputError
from calib.units import parse_quantity, parse_value_with_error


@pytest.mark.parametrize(
    ("text", "quantity", "expected"),
    [
        ("3.5 kN/m", "stiffness", 3500.0),
        ("3500", "stiffness", 3500.0),
        ("2 s", "time", 2.0),
        ("1 1/um", "inverse_length", 1e6),
        ("100 mN", "force", 0.1),
        ("6e4 N*s/m", "viscous", 6e4),
        ("0.4 um/s", "velocity", 4e-7),
        ("400 nm/s", "velocity", 4e-7),
        ("17 degC", "temperature", 290.15),
    ],
)
def test_parse_quantity(text, quantity, expected):
    assert parse_quantity(text, quantity) == pytest.approx(expected, rel=1e-12)


def test_value_with_error():
    assert parse_value_with_error("100 +- 5 mN", "force") == pytest.approx((0.1, 0.005))
    assert parse_value_with_error("(100 ± 5) mN", "force") == pytest.approx((0.1, 0.005))
    assert parse_value_with_error("17 +- 0.5 degC", "temperature") == pytest.approx((290.15, 0.5))
    assert parse_value_with_error("2 s", "time") == (2.0, None)


@pytest.mark.parametrize(
    ("text", "quantity", "match"),
    [
        ("3.5 kN", "stiffness", "not a unit of stiffness"),
        ("3.5 furlongs/fortnight^7", "stiffness", "unknown or malformed unit|not a unit"),
        ("3.5 blorbs", "stiffness", "unknown or malformed unit"),
        ("fast", "velocity", "cannot read"),
        ("100 +- -5 mN", "force", "error"),
    ],
)
def test_bad_quantities_name_the_value(text, quantity, match):
    with pytest.raises(InputError, match=match):
        parse_value_with_error(text, quantity, name="opt")


def test_unit_expressions_that_would_make_pint_evaluate_numbers_are_refused():
    with pytest.raises(InputError, match="malformed unit"):
        parse_quantity("1 m*10**10**10", "length", name="opt")

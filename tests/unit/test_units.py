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
        # "so much per unit", as the --fix k=0.005/um example in calib fit --help writes it
        ("0.005/um", "inverse_length", 5e3),
        ("5e3 /m", "inverse_length", 5e3),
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


def test_lab_unit_spellings():
    from calib.units import unit_factor

    assert unit_factor("microns", "length") == (1e-6, 0.0)
    assert unit_factor("mic", "length") == (1e-6, 0.0)  # xlook
    assert unit_factor("µm/s", "velocity")[0] == pytest.approx(1e-6)
    assert unit_factor("sec", "time") == (1.0, 0.0)
    assert unit_factor("MPa", "pressure") == (1e6, 0.0)
    assert unit_factor("°C", "temperature") == (1.0, 273.15)
    for word in (".", "-", "none", ""):
        assert unit_factor(word, "dimensionless") == (1.0, 0.0)


def test_scaled_units_and_relative_units():
    from calib.units import is_relative_unit, scaled_unit_factor

    assert scaled_unit_factor("0.25 um", "length")[0] == pytest.approx(2.5e-7)
    assert scaled_unit_factor("um", "length") == (1e-6, 0.0)
    with pytest.raises(InputError, match="non-zero"):
        scaled_unit_factor("0 um", "length")
    assert is_relative_unit("%") and is_relative_unit("ppm") and is_relative_unit("1")
    assert not is_relative_unit("") and not is_relative_unit("um/s")

"""Number formatting, Kass-Raftery wording and Markdown escaping of the report."""

from __future__ import annotations

import math

import pytest

from calib.reporting.content import format_number, format_value_error, kass_raftery_wording
from calib.reporting.markdown import markdown_escape


@pytest.mark.parametrize(
    ("value", "error", "expected"),
    [
        (1.23456, 0.0123, "1.235 ± 0.012"),
        (2.5e6, 3.1e4, "(2.500 ± 0.031)e+06"),
        (3.2, 0.21, "3.20 ± 0.21"),
        (-30.5, 1.5, "-30.5 ± 1.5"),
        (1.0e-7, 2.0e-9, "(1.000 ± 0.020)e-07"),
        (1234.5, 25.0, "1234 ± 25"),
        (2.0, None, "2"),
        (2.0, math.nan, "2"),
        (None, 0.1, "—"),
        (math.nan, 0.1, "NaN"),
    ],
)
def test_format_value_error(value, error, expected):
    assert format_value_error(value, error) == expected


@pytest.mark.parametrize(
    ("value", "expected"),
    [(0.0, "0"), (1.5, "1.5"), (2.5e6, "2.500e+06"), (3, "3"), (True, "yes"), (None, "—")],
)
def test_format_number(value, expected):
    assert format_number(value) == expected


@pytest.mark.parametrize(
    ("log_bf", "expected"),
    [
        (0.5, "not worth more than a bare mention (for model II)"),
        (2.0, "positive evidence for model II"),
        (-4.0, "strong evidence for model I"),
        (6.0, "very strong evidence for model II"),
    ],
)
def test_kass_raftery_wording_uses_the_two_ln_b_scale(log_bf, expected):
    assert kass_raftery_wording(log_bf) == expected


def test_markdown_escape_makes_markup_literal():
    assert markdown_escape("<script>alert(1)</script>") == "&lt;script&gt;alert(1)&lt;/script&gt;"
    assert markdown_escape("a|b") == r"a\|b"
    assert markdown_escape("[x](javascript:1)") == r"\[x\](javascript:1)"
    assert markdown_escape("line\nbreak") == "line break"
    # underscores inside words stay readable; those that could start emphasis are escaped
    assert markdown_escape("sigma_rel") == "sigma_rel"
    assert markdown_escape("_em_") == r"\_em\_"

"""The command-line skeleton: help, version, user errors without tracebacks."""

from __future__ import annotations

import subprocess
import sys

import pytest

from calib import __version__
from calib.cli import COMMANDS, main


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_version(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert __version__ in capsys.readouterr().out


def test_python_dash_m_calib_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "calib", "--version"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0
    assert __version__ in proc.stdout


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "commands" in capsys.readouterr().out


def test_unknown_option_gets_the_subcommand_usage_and_a_suggestion(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["phase", "--model", "II", "--k", "3000", "--tua", "2"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "usage: calib phase" in err and "usage: calib [" not in err
    assert "unrecognized arguments: --tua 2 (did you mean --tau?)" in err
    with pytest.raises(SystemExit):
        main(["synth", "vc_table", "--k", "3000", "--nosie", "3%"])
    err = capsys.readouterr().err
    assert "usage: calib synth vc_table" in err and "did you mean --noise?" in err


def test_phase_help_explains_a1(capsys):
    with pytest.raises(SystemExit):
        main(["phase", "--help"])
    out = capsys.readouterr().out
    assert "first Lyapunov coefficient" in out and "a1 > 0 means subcritical" in out


def test_lists_mixing_bare_numbers_and_units_are_errors(capsys):
    assert main(["phase", "--model", "II", "--k", "3,5 kN/m"]) == 2
    err = capsys.readouterr().err
    assert "item '3' has no unit while '5 kN/m' has one" in err
    assert "did you mean 3.5 kN/m?" in err


def test_a_bare_number_is_si_and_the_unit_assumed_is_said(capsys):
    assert main(["phase", "--model", "II", "--k", "3000", "--tau", "2 s"]) == 0
    captured = capsys.readouterr()
    assert captured.err.strip() == "calib: note: --k 3000 has no unit; taken as SI (N/m)"
    assert "3000" in captured.out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--k", "free", "--fix", "k=0.005/um"], "give the stiffness once"),
        (["--states", "²"], "--states '²': give whole numbers >= 1"),
        (["--steps", "1,x"], "--steps '1,x': give whole numbers >= 1"),
    ],
)
def test_fit_record_options_are_checked_before_anything_runs(tmp_path, capsys, args, message):
    record = tmp_path / "r.csv"
    record.write_text("t [s],load_point_displacement [um],mu\n0,0,0.6\n1,1,0.6\n")
    assert main(["fit", str(record), "--model", "aging", *args]) == 2
    assert message in capsys.readouterr().err


def test_fix_takes_the_noise_models_parameters_as_the_fit_does():
    """--fix knows every name the fit accepts: a law's parameters and the nuisance
    parameters of the data's noise model (sigma_mu, phi, trend, noise)."""
    from calib.commands.options import parse_fixed
    from calib.errors import InputError

    fixed = parse_fixed(["sigma_mu=5e-4", "phi=0.5", "trend=2/mm"], ["aging"])
    assert fixed == pytest.approx({"sigma_mu": 5e-4, "phi": 0.5, "trend": 2000.0})
    with pytest.raises(InputError, match=r"not a parameter of aging or of a noise model"):
        parse_fixed(["bogus=1"], ["aging"])


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5"])
def test_fit_workers_takes_a_whole_number_or_auto(capsys, bad):
    with pytest.raises(SystemExit) as exc:
        main(["fit", "data/hexadecane.csv", "--workers", bad])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--workers" in err and "whole number >= 1 or 'auto'" in err


def test_fit_workers_default_is_auto():
    import argparse

    from calib.commands import fit

    parser = argparse.ArgumentParser()
    fit.add_arguments(parser)
    assert parser.parse_args(["x.csv"]).workers == "auto"
    assert parser.parse_args(["x.csv", "--workers", "AUTO"]).workers == "auto"
    assert parser.parse_args(["x.csv", "--workers", "3"]).workers == 3


def test_progress_bars_of_parallel_stages_take_free_lines():
    """Two laws' stages advance at once (--workers): each label keeps its own bar, a bar
    closes when complete, and a new one takes the lowest free line."""
    from calib.commands.options import _Bars

    bars = _Bars()
    bars("law I evidence", 0, 10)
    bars("law II evidence", 0, 10)
    assert bars.positions == {"law I evidence": 0, "law II evidence": 1}
    bars("law I evidence", 10, 10)  # complete: closed
    assert list(bars.bars) == ["law II evidence"]
    bars("law I nested", 0, 5)
    assert bars.positions["law I nested"] == 0
    bars("law II evidence", 5, 10)
    assert bars.bars["law II evidence"].n == 5
    bars.close()


def test_a_kernel_being_compiled_is_announced_with_its_time(capsys):
    """A first run after install compiles numba kernels for minutes: the stage lines
    say so (and nothing is said when the machine code comes from the cache)."""
    from numba import njit

    from calib.commands.options import progress_reporter

    @njit
    def _fresh(x):
        return x + 1

    with progress_reporter(True):
        assert _fresh(1) == 2
        assert _fresh(2) == 3  # compiled once
    err = capsys.readouterr().err
    assert err.count("compiling test_cli.") == 1 and "._fresh (once" in err, err
    assert "._fresh in " in err
    with progress_reporter(False):
        _fresh(1.5)  # a new specialisation, compiled quietly
    assert "compiling" not in capsys.readouterr().err

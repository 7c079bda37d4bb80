"""A fit loads (and on a fresh install compiles) only the engines its data need."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "data" / "hexadecane.csv"

PROBE = """
import sys
import calib
calib.fit([sys.argv[1]], models=["I", "II"], posterior=False)
print(sorted(m for m in sys.modules if m.startswith("calib.simulation")))
"""


def test_a_fit_of_sfa_data_does_not_load_the_rate_and_state_engine():
    """Its kernel is compiled eagerly on import: on a fresh install, importing it cost
    the hexadecane main job minutes of compilation for a function it never calls."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, str(DATA)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    loaded = done.stdout.strip().splitlines()[-1]
    assert "calib.simulation.kernel" in loaded  # the models' own integrator
    assert "rsf_kernel" not in loaded and "rate_state" not in loaded, loaded

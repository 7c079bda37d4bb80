"""The README's Python examples run as written (its code blocks, in order), in a
scratch directory holding a copy of the data file they read."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), re.M | re.S)


def test_readme_python_examples_run(tmp_path, monkeypatch, capsys):
    blocks = _python_blocks()
    assert len(blocks) >= 2, "README.md lost a ```python block"
    (tmp_path / "data").mkdir()
    shutil.copy(ROOT / "data" / "hexadecane.csv", tmp_path / "data")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)  # the repository's own text
    # the API example: a typed result, its summary, an estimate and a written report
    result = namespace["result"]
    assert "law II" in capsys.readouterr().out
    tau = namespace["tau"]
    assert tau.ci95[0] < tau.value < tau.ci95[1]
    assert (tmp_path / "reports" / "hexadecane-python" / "report.html").is_file()
    assert set(result.laws) == {"I", "II"}
    # the dry-law example, checked against the closed forms it names
    values = namespace["values"]
    k_c = namespace["calib"].laws.get_law("aging").critical_stiffness(values, 1e-6)
    assert k_c == pytest.approx((values["b"] - values["a"]) / values["Dc"], rel=1e-12)
    record = namespace["record"]
    assert record.mu.shape == (41,) and np.all(np.isfinite(record.mu))
    assert namespace["heal"].beta_heal > 0  # the aging law heals with hold time

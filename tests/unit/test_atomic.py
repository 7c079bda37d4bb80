"""Atomic writes of the report layer and of summary.json."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from calib import atomic as report_io
from calib.atomic import atomic_write_bytes, atomic_write_text, to_jsonable, write_json_atomic


def test_atomic_write_text_creates_and_replaces(tmp_path):
    path = tmp_path / "report.html"
    atomic_write_text(path, "old")
    atomic_write_text(path, "new ü")
    assert path.read_text(encoding="utf-8") == "new ü"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


def test_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "report.html"
    path.write_text("previous report")

    def fail(fd):
        # the new bytes are in the temporary file by now: the write is interrupted mid-way
        raise OSError("disk full")

    monkeypatch.setattr(report_io.os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(path, "half a new report")
    assert path.read_text() == "previous report"
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_keyboard_interrupt_before_replace_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "figure.png"
    path.write_bytes(b"old png")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_io.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_bytes(path, b"new png")
    assert path.read_bytes() == b"old png"
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]


def test_overwrite_keeps_permissions_and_new_files_are_readable(tmp_path):
    path = tmp_path / "summary.json"
    atomic_write_bytes(path, b"{}")
    assert path.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    os.chmod(path, 0o640)
    atomic_write_bytes(path, b"[]")
    assert path.stat().st_mode & 0o777 == 0o640


def test_write_json_atomic_converts_numpy_paths_and_non_finite(tmp_path):
    obj = {
        "seed": np.int64(3),
        "value": np.float64(1.5),
        "array": np.arange(3),
        "path": Path("data/x.csv"),
        "nan": math.nan,
        "inf": np.float64(np.inf),
        "pair": (1, 2),
        "flag": np.bool_(True),
    }
    path = write_json_atomic(tmp_path / "summary.json", obj)
    text = path.read_text()
    assert text.endswith("\n")
    back = json.loads(text)  # strict JSON: no NaN tokens
    assert back == {
        "seed": 3,
        "value": 1.5,
        "array": [0, 1, 2],
        "path": "data/x.csv",
        "nan": None,
        "inf": None,
        "pair": [1, 2],
        "flag": True,
    }


def test_to_jsonable_rejects_unknown_objects_by_name():
    with pytest.raises(TypeError, match="cannot write a object to JSON"):
        to_jsonable(object())

"""``calib reduce`` and ``--reduce``: the reduced record as calib CSV with the raw file's
sha256 and the recipe in its header; bad recipes exit 2 with file:line:column messages;
the lines not applied are listed; inspect, extract and fit reduce on the fly. The raw run
and its recipes come from test_reduce.py (built there byte by byte)."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest
from test_reduce import (
    CONTACT,
    TOML_RECIPE,
    XLOOK_SCRIPT,
    N,
    expected_columns,
    raw_run,
    xlook_bytes,
)

from calib.cli import main
from calib.io import FrictionRecord, load_file


@pytest.fixture
def run_files(tmp_path):
    channels, _ = raw_run()
    raw = tmp_path / "p9999raw"
    raw.write_bytes(xlook_bytes(channels))
    script = tmp_path / "p9999_r"
    script.write_text(XLOOK_SCRIPT)
    toml = tmp_path / "p9999.toml"
    toml.write_text(TOML_RECIPE)
    return raw, script, toml, channels


def _header(path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        key, eq, value = line[1:].partition("=")
        if eq and "|" not in key:
            out[key.strip()] = value.strip()
    return out


@pytest.mark.parametrize("which", ["xlook", "toml"])
def test_reduce_writes_calib_csv_with_the_raw_sha256_and_the_recipe(
    run_files, tmp_path, which, capsys
):
    raw, script, toml, channels = run_files
    recipe = script if which == "xlook" else toml
    out = tmp_path / "reduced.csv"
    assert main(["reduce", str(raw), str(recipe), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    header = _header(out)
    assert header["kind"] == "friction_record"
    assert header["raw_sha256"] == hashlib.sha256(raw.read_bytes()).hexdigest()
    assert header["recipe_sha256"] == hashlib.sha256(recipe.read_bytes()).hexdigest()
    assert json.loads(header["recipe"]) == recipe.read_text()
    assert header["recipe_format"] == which and f"wrote {out}" in printed
    # the file reads back as a friction record with the reduced numbers, in SI
    record = load_file(out)
    want = expected_columns(channels)
    assert isinstance(record, FrictionRecord) and record.n_rows == N - CONTACT
    np.testing.assert_allclose(record.t, want["Time"], rtol=1e-15)
    np.testing.assert_allclose(record.load_point_displacement, want["LP_disp"] * 1e-6, rtol=1e-14)
    np.testing.assert_allclose(record.shear_stress, want["Shear_stress"] * 1e6, rtol=1e-14)
    np.testing.assert_allclose(record.mu, want["mu"], rtol=1e-15)
    assert not [w for w in record.warnings if "recipe" in w or "sha256" in w]


def test_the_out_folder_is_made_and_an_unwritable_out_is_a_user_error(run_files, tmp_path, capsys):
    raw, script, _, _ = run_files
    out = tmp_path / "new" / "folder" / "reduced.csv"
    assert main(["reduce", str(raw), str(script), "--out", str(out)]) == 0
    assert load_file(out).n_rows == N - CONTACT
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["reduce", str(raw), str(script), "--out", str(blocker / "x.csv")]) == 2
    assert "cannot write the reduced record" in capsys.readouterr().err


def test_lines_not_applied_are_listed_with_their_numbers(run_files, tmp_path, capsys):
    raw, script, _, _ = run_files
    out = tmp_path / "reduced.csv"
    assert main(["reduce", str(raw), str(script), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    lines = XLOOK_SCRIPT.splitlines()
    comments = out.read_text()
    for word in ("read p9999raw", "plotall 6 7", "qi 1 7 9"):
        number = next(i for i, line in enumerate(lines, 1) if line.startswith(word))
        assert f"note: line {number}: '{word}" in printed
        assert f"# not applied | line {number}: '{word}" in comments


@pytest.mark.parametrize(
    ("name", "text", "where"),
    [
        ("bad.toml", "[[step]]\nop = 'math'\nout = 'mu'\nexpr = 'Vert_load / / 2'\n", ":4:21:"),
        ("bad_r", "begin\nmath 1 * 2 = 3 a b\nsummation 1 x Time sec\nend\n", ":3:13:"),
        ("late_r", "begin\nzero 2 5000\nend\n", ":2:1:"),
    ],
)
def test_a_bad_recipe_exits_2_naming_file_line_and_column(run_files, tmp_path, name, text, where):
    raw = run_files[0]
    recipe = tmp_path / name
    recipe.write_text(text)
    out = tmp_path / "reduced.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "calib", "reduce", str(raw), str(recipe), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert f"{recipe}{where}" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_inspect_reduce_gives_the_fields_and_the_provenance(run_files, capsys):
    raw, script, _, channels = run_files
    assert main(["inspect", "--json", str(raw), "--reduce", str(script)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["kind"] == "friction_record" and obj["n_rows"] == N - CONTACT
    want = expected_columns(channels)
    np.testing.assert_allclose(obj["data"]["normal_stress"], want["Nor_stress"] * 1e6)
    assert (
        obj["metadata"]["recipe_sha256"]["value"] == hashlib.sha256(script.read_bytes()).hexdigest()
    )


def test_extract_reduce_finds_the_velocity_step(run_files, capsys):
    raw, _, toml, _ = run_files
    assert main(["extract", str(raw), "--reduce", str(toml), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert "step_up" in json.dumps(obj["segments"])
    assert obj["reduced"]["recipe_sha256"] == hashlib.sha256(toml.read_bytes()).hexdigest()
    assert obj["reduced"]["raw_sha256"] == hashlib.sha256(raw.read_bytes()).hexdigest()


def test_fit_is_given_the_reduced_record_and_records_the_recipe(run_files, monkeypatch):
    import calib.fitting as fitting
    import calib.io

    raw, script, _, _ = run_files
    seen = {}

    class Stop(Exception):
        pass

    real = calib.io.load_experiment

    def spy(files, **reading):
        seen["experiment"] = real(files, **reading)
        raise Stop

    monkeypatch.setattr(calib.io, "load_experiment", spy)
    with pytest.raises(Stop):
        fitting.fit([raw], fitting.FitSettings(posterior=False), reduce=script)
    (record,) = fitting._file_records(seen["experiment"], fitting._Staging(None))
    assert record.sha256 == hashlib.sha256(raw.read_bytes()).hexdigest()
    assert record.metadata["recipe_sha256"].value == hashlib.sha256(script.read_bytes()).hexdigest()
    assert json.loads(record.metadata["recipe"].value) == XLOOK_SCRIPT


def test_a_pipeline_reads_its_files_through_the_reduce_recipe(run_files, tmp_path, monkeypatch):
    import calib.jobs
    from calib.pipeline import PipelineError, load_pipeline

    raw, script, _, _ = run_files
    pipeline = tmp_path / "run.toml"
    pipeline.write_text(
        f'kind = "fit"\nposterior = false\n[data]\nfiles = ["{raw.name}"]\n'
        f'reduce = "{script.name}"\n'
    )
    loaded = load_pipeline(pipeline)
    assert loaded.reduce == script
    seen = {}
    monkeypatch.setattr(
        calib.jobs, "fit_and_report", lambda files, settings, **kw: seen.update(kw) or tmp_path
    )
    calib.jobs.run_pipeline(loaded)
    assert seen["reduce"] == script
    # a recipe that cannot be read is an error of the pipeline, with its line and column
    bad = tmp_path / "bad_r"
    bad.write_text("begin\nzero x 1\nend\n")
    pipeline.write_text(pipeline.read_text().replace(script.name, bad.name))
    with pytest.raises(PipelineError, match=rf"(?s)\[data\] reduce: .*{bad}:2:6:"):
        load_pipeline(pipeline)


def test_extract_reduce_of_a_run_whose_first_rows_have_no_normal_stress(tmp_path, capsys):
    # a raw xlook run (built byte by byte, test_reduce.xlook_bytes) whose first rows
    # have a normal stress of 0 or a bit either side, reduced by a script that keeps
    # them: the rows with a normal stress <= 0 are left out with a warning naming the
    # raw file's records, instead of refusing the record
    channels, _ = raw_run()
    raw = tmp_path / "p9999raw"
    raw.write_bytes(xlook_bytes(channels))
    script = tmp_path / "keep_r"
    script.write_text(XLOOK_SCRIPT.replace("r_row 0 59\n", ""))
    sn = np.asarray(channels[4][2])
    assert np.all(np.abs(sn[:CONTACT]) <= 1) and (sn[:CONTACT] <= 0).any()
    assert main(["extract", str(raw), "--reduce", str(script), "--json"]) == 0
    captured = capsys.readouterr()
    obj = json.loads(captured.out)
    assert "step_up" in json.dumps(obj["segments"])
    assert obj["reduced"]["raw_sha256"] == hashlib.sha256(raw.read_bytes()).hexdigest()
    record = load_file(raw, reduce=script)
    out = np.flatnonzero(sn <= 0)  # 0: mu = 0/0, not finite; < 0: normal stress <= 0
    assert record.n_rows == N - out.size and record.info.left_out == tuple(out + 1)
    assert any(
        w.startswith(f"in all, {out.size} row(s) after the recipe are left out: record(s) ")
        for w in record.warnings
    )
    # --rows would shift the recipe's row numbers: refused, exit 2, saying why
    assert main(["extract", str(raw), "--reduce", str(script), "--rows", "61:"]) == 2
    assert "--rows and a reduction recipe" in capsys.readouterr().err


def test_inspect_reduce_of_a_recipe_that_makes_no_record_exits_2(run_files, tmp_path, capsys):
    # the reduced record is what is inspected: a recipe whose result is not one is an
    # error saying why, not the raw channels shown as if no recipe had been given
    raw = run_files[0]
    recipe = tmp_path / "bad.toml"
    recipe.write_text("[[step]]\nop = 'rename'\ncolumn = '#1'\nname = 'x'\n")
    assert main(["inspect", str(raw), "--reduce", str(recipe)]) == 2
    captured = capsys.readouterr()
    assert "not a friction record" in captured.err and "channels (" not in captured.out


def test_reduce_takes_the_encoding_of_a_text_raw_file(tmp_path, capsys):
    # read as Latin-1 (as asked), the UTF-8 column 'Länge' is 'LÃ¤nge', the recipe's name
    text = tmp_path / "raw.txt"
    rows = "".join(f"{i * 0.1:.1f}\t{i * 2.0}\t0.6\n" for i in range(20))
    text.write_bytes(("Time (s)\tLänge (um)\tmu\n" + rows).encode("utf-8"))
    recipe = tmp_path / "r.toml"
    recipe.write_text("[[step]]\nop = 'rename'\ncolumn = 'LÃ¤nge'\nname = 'LP_disp'\n")
    assert main(["reduce", str(text), str(recipe), "--encoding", "latin-1"]) == 0
    assert "LP_disp [um] -> load_point_displacement" in capsys.readouterr().out
    assert main(["reduce", str(text), str(recipe), "--encoding", "nope"]) == 2
    assert "unknown text encoding" in capsys.readouterr().err

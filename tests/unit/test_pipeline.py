"""Pipeline files: strict schema, mapping to FitSettings, the validation runner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from calib import fitting, jobs, pipeline
from calib.fitting import FitSettings
from calib.laws import PriorSpec
from calib.pipeline import FitPipeline, PipelineError, ValidationPipeline, load_pipeline

PIPELINES = Path(__file__).resolve().parents[2] / "pipelines"


def write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def data_file(tmp_path):
    path = tmp_path / "vc.csv"
    path.write_text("k [N/m],Vc [m/s]\n1000,4e-7\n", encoding="utf-8")
    return path


def test_fit_pipeline_maps_to_fit_settings(tmp_path, data_file):
    path = write(
        tmp_path,
        """
kind = "fit"
posterior = false
[data]
files = ["vc.csv"]
[models]
fit = ["II"]
[priors.tau]
dist = "log-uniform"
low = "10 ms"
high = "1 min"
[priors.load]
dist = "normal"
mu = "100 mN"
sigma = "20 mN"
[fixed]
theta_M = 1.2
[sampler]
walkers = 16
max_steps = 500
n_tau = 30
seed = 7
workers = 2
scheduler = ""
progress = false
[evidence]
temperatures = 8
exponent = 4
[output]
dir = "out"
""",
    )
    p = load_pipeline(path)
    assert isinstance(p, FitPipeline)
    assert p.files == (data_file,)
    s = p.settings
    assert s.models == ("II",)
    assert s.priors["tau"] == PriorSpec("log-uniform", low=pytest.approx(0.01), high=60.0)
    assert s.priors["load"].mu == pytest.approx(0.1) and s.priors["load"].sigma == 0.02
    assert s.fixed == {"theta_M": 1.2}
    assert (s.walkers, s.max_steps, s.n_tau, s.seed) == (16, 500, 30.0, 7)
    assert (s.workers, s.scheduler, s.posterior) == (2, None, False)
    assert (s.temperatures, s.exponent) == (8, 4.0)
    assert p.out_dir == tmp_path / "out" and p.progress is False


def test_a_prior_the_fit_cannot_build_is_refused_before_anything_runs(tmp_path, data_file):
    """alpha is sampled in log10: a normal prior on it is an error of the file, not a late
    failure after the estimators (issue: the schema must accept exactly what runs)."""
    body = '[priors.alpha]\ndist = "normal"\nmu = "1 1/um"\nsigma = "0.2 1/um"\n'
    path = write(tmp_path, f'kind = "fit"\n{body}[data]\nfiles = ["vc.csv"]\n')
    with pytest.raises(PipelineError, match=r"\[priors\.alpha\]: .*only 'log-uniform'"):
        load_pipeline(path)


def test_empty_fit_pipeline_takes_fit_settings_defaults(tmp_path, data_file):
    path = write(tmp_path, 'kind = "fit"\n[data]\nfiles = ["vc.csv"]\n')
    assert load_pipeline(path).settings == FitSettings()


def test_shipped_hexadecane_is_calib_fit_defaults():
    p = load_pipeline(PIPELINES / "hexadecane.toml", check_files=False)
    assert p.settings == FitSettings(models=("I", "II"))
    assert p.out_dir.resolve() == (PIPELINES.parent / "reports/hexadecane").resolve()
    assert [f.resolve() for f in p.files] == [(PIPELINES.parent / "data/hexadecane.csv")]


def test_shipped_velocity_step_is_its_calib_fit_command():
    # calib fit data/velstep4_BRAVA_expb819_basalt.txt --model aging,slip --k free
    p = load_pipeline(PIPELINES / "velocity_step.toml", check_files=False)
    assert p.settings == FitSettings(models=("aging", "slip"), free=("k",))
    assert [f.name for f in p.files] == ["velstep4_BRAVA_expb819_basalt.txt"]


def test_records_table_maps_to_fit_settings(tmp_path, data_file):
    body = (
        'kind = "fit"\n[data]\nfiles = ["vc.csv"]\n[models]\nfit = ["aging"]\n'
        '[records]\nstates = [1, 2]\nfree = ["k"]\n'
        'steps = [1, 3]\njoint = true\ntrend = "linear"\nnoise = "ar1"\n'
        '[evidence]\nmethod = "ladder"\n'
    )
    s = load_pipeline(write(tmp_path, body)).settings
    assert (s.states, s.free, s.steps, s.joint, s.trend, s.noise, s.evidence) == (
        (1, 2),
        ("k",),
        (1, 3),
        True,
        "linear",
        "ar1",
        "ladder",
    )


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("[records]\nsteps = 'some'", r"\[records\] steps"),
        ("[records]\nnoise = 'pink'", r"\[records\] noise: expected one of"),
        ("[evidence]\nmethod = 'guess'", r"\[evidence\] method: expected one of"),
        (
            "[sampler]\nwalkers = 'many'",
            r"x\.toml: \[sampler\] walkers: expected an integer, got 'many'",
        ),
        ("[sampler]\nwalkrs = 32", r"\[sampler\] walkrs: unknown key"),
        ("colour = 'red'", r"x\.toml: colour: unknown key"),
        ("[priors.tau]\ndist = 'log-uniform'\nlow = '2 parsec'\nhigh = 1", r"\[priors\.tau\] low"),
        ("[priors.tau]\ndist = 'cauchy'", r"\[priors\.tau\] dist: expected one of"),
        ("[priors.tau]\ndist = 'normal'\nmu = 1", r"\[priors\.tau\]: dist = 'normal' needs sigma"),
        ("[priors.zeta]\ndist = 'normal'", r"\[priors\.zeta\]: unknown parameter"),
        ("[models]\nfit = ['III']", r"\[models\] fit: unknown friction law 'III'"),
        ("[evidence]\nexponent = true", r"\[evidence\] exponent: expected a number"),
    ],
)
def test_each_error_names_the_key(tmp_path, data_file, body, message):
    path = write(tmp_path, f'kind = "fit"\n{body}\n[data]\nfiles = ["vc.csv"]\n')
    with pytest.raises(PipelineError, match=message):
        load_pipeline(path)


def test_missing_file_and_every_problem_listed_at_once(tmp_path):
    path = write(
        tmp_path,
        """
kind = "fit"
[data]
files = ["nowhere.csv"]
[sampler]
walkers = "many"
seed = -1
[evidence]
temperatures = 1.5
""",
    )
    with pytest.raises(PipelineError) as info:
        load_pipeline(path)
    problems = info.value.problems
    assert len(problems) == 4, problems
    text = str(info.value)
    assert "[data] files[0]: file not found: 'nowhere.csv'" in text
    assert "[sampler] walkers" in text and "[sampler] seed" in text
    assert "[evidence] temperatures" in text
    assert all(line.startswith(str(path)) for line in text.splitlines())


def test_bad_kind_and_bad_toml(tmp_path):
    with pytest.raises(PipelineError, match="kind: expected one of"):
        load_pipeline(write(tmp_path, 'kind = "dance"\n'))
    with pytest.raises(PipelineError, match="not valid TOML"):
        load_pipeline(write(tmp_path, "kind = \n"))
    with pytest.raises(PipelineError, match="file not found"):
        load_pipeline(tmp_path / "absent.toml")


def test_pipeline_error_is_a_user_error(tmp_path):
    from calib.cli import main

    path = write(tmp_path, 'kind = "fit"\n[sampler]\nwalkers = "many"\n[data]\nfiles = []\n')
    assert main(["run", str(path)]) == 2


def test_shipped_pipelines_parse():
    val = load_pipeline(PIPELINES / "synthetic_validation.toml")
    assert isinstance(val, ValidationPipeline)
    assert set(val.truths) == {"I", "II"} and len(val.stiffnesses) == 10
    assert val.noise == 0.03 and val.truths["II"]["alpha"] == pytest.approx(1e6)
    paper = load_pipeline(PIPELINES / "batista_carlson_1998.toml")
    assert paper.kind == "paper"
    assert paper.params.tau == 2.0 and paper.params.alpha == pytest.approx(1e6)
    assert paper.bifurcation_II.stiffnesses == (35e3, 3.5e3)
    assert paper.out_dir == (PIPELINES / "../reports/batista_carlson_1998")


def test_paper_pipeline_errors_name_keys(tmp_path):
    path = write(
        tmp_path,
        """
kind = "paper"
[traces]
stiffness = "3.5 kN"
[hysteresis]
count = "many"
tolerence = 1e-7
""",
    )
    with pytest.raises(PipelineError) as info:
        load_pipeline(path)
    text = str(info.value)
    assert "[traces] stiffness" in text and "stiffness" in text
    assert "[hysteresis] count: expected an integer" in text
    assert "[hysteresis] tolerence: unknown key" in text


def fake_result(truth_model: str):
    """A FitResult as a fit of a replica would write it: model I's alpha interval misses
    the truth, model II's covers it; the evidence favours the true model."""
    from calib.results import (
        BayesFactorRecord,
        Diagnostics,
        EvidenceEstimates,
        FitResult,
        Ladder,
        ModelResult,
        PosteriorParameter,
        ThermodynamicEvidence,
        ValueWithError,
    )

    def par(median, lo, hi):
        return PosteriorParameter("", median, lo, hi, median)

    def model(alpha, log_z):
        ev = EvidenceEstimates(
            laplace=None,
            bic=None,
            thermodynamic=ThermodynamicEvidence(log_z, 0.1, 0.1, 0.0),
            stepping_stone=ValueWithError(log_z, 0.1),
            ladder=Ladder([], [], []),
        )
        diag = Diagnostics(0.5, {}, 100, 50.0, "", "")
        return ModelResult(
            {"tau": par(2.1, 1.5, 2.9), "alpha": alpha}, log_z, 0.1, 1.0, 3, [], True, diag, ev
        )

    lz = {"I": 1.0, "II": 4.0} if truth_model == "II" else {"I": 4.0, "II": 3.0}
    models = {
        "I": model(par(1.3e6, 1.1e6, 1.5e6), lz["I"]),
        "II": model(par(1e6, 0.9e6, 1.1e6), lz["II"]),
    }
    bf = BayesFactorRecord(lz["II"] - lz["I"], 0.1, "", "II" if lz["II"] > lz["I"] else "I")
    return FitResult(
        "test",
        "",
        1,
        "",
        settings={"models": ["I", "II"]},
        models=models,
        bayes_factors={"II_vs_I": bf},
    )


VALIDATION = """
kind = "validation"
[truth.I]
tau = "2 s"
alpha = "1 1/um"
[truth.II]
tau = "2 s"
alpha = "1 1/um"
[design]
stiffnesses = ["700 N/m", "3.5 kN/m", "35 kN/m"]
noise = 0.03
replicas = 2
seed = 3
[sampler]
walkers = 8
"""


def test_validation_runner_with_a_fake_fit(tmp_path, monkeypatch):
    from calib.io import load_file

    calls = []

    def fake_run_fit(files, settings, *, out_dir, command="", progress=None):
        assert settings.posterior and settings.walkers == 8
        table = load_file(files[0])
        assert len(table.k) == 3
        truth_model = "II" if "truth_II" in Path(files[0]).name else "I"
        calls.append(truth_model)
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(fake_result(truth_model).to_json(), encoding="utf-8")
        return out

    monkeypatch.setattr(fitting, "run_fit", fake_run_fit)
    p = load_pipeline(write(tmp_path, VALIDATION))
    written = jobs.run_pipeline(p, out_dir=tmp_path / "val")
    assert calls == ["I", "I", "II", "II"]
    result = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert {Path(w).name for w in written} == {"validation.json", "report.html"}
    assert result["summary"]["I"]["coverage_95"] == {"tau": 1.0, "alpha": 0.0}
    assert result["summary"]["II"]["coverage_95"] == {"tau": 1.0, "alpha": 1.0}
    assert result["summary"]["I"]["model_choice_rate"] == 1.0
    assert result["summary"]["II"]["model_choice_rate"] == 1.0
    row = result["replicas"][0]
    assert row["estimates"]["I"]["tau"]["median"] == 2.1
    assert row["log_bayes_factors"] == {"II_vs_I": -1.0}
    assert row["truth"]["tau"] == 2.0
    html = (tmp_path / "val" / "report.html").read_text()
    assert "data:image/png;base64," in html and "<script" not in html
    # the synthetic tables are seeded: a second run writes the same data
    first = (tmp_path / "val" / "data" / "truth_II_replica_01.csv").read_text()
    jobs.run_pipeline(p, out_dir=tmp_path / "val2")
    assert (tmp_path / "val2" / "data" / "truth_II_replica_01.csv").read_text() == first


def test_validation_rejects_stiffness_above_k_max(tmp_path, monkeypatch):
    monkeypatch.setattr(fitting, "run_fit", lambda *a, **k: pytest.fail("must not fit"))
    text = VALIDATION.replace('"35 kN/m"]', '"80 kN/m"]')
    p = load_pipeline(write(tmp_path, text))
    with pytest.raises(pipeline.InputError, match=r"\[design\] stiffnesses: no stick slip"):
        jobs.run_pipeline(p, out_dir=tmp_path / "val")


def test_validation_log_range_design(tmp_path):
    text = VALIDATION.replace(
        'stiffnesses = ["700 N/m", "3.5 kN/m", "35 kN/m"]',
        'stiffnesses = { from = "100 N/m", to = "10 kN/m", count = 3 }',
    )
    p = load_pipeline(write(tmp_path, text))
    assert p.stiffnesses == pytest.approx((100.0, 1000.0, 10000.0))
    bad = VALIDATION.replace('stiffnesses = ["700 N/m", "3.5 kN/m", "35 kN/m"]', "stiffnesses = 5")
    with pytest.raises(PipelineError, match=r"\[design\] stiffnesses: expected a list"):
        load_pipeline(write(tmp_path, bad))


def test_pipeline_workers_auto(tmp_path, data_file):
    head = 'kind = "fit"\n[data]\nfiles = ["vc.csv"]\n[sampler]\n'
    path = write(tmp_path, head + 'workers = "auto"\n')
    assert load_pipeline(path).settings.workers == "auto"
    bad = write(tmp_path, head + 'workers = "many"\n')
    with pytest.raises(PipelineError, match="workers"):
        load_pipeline(bad)

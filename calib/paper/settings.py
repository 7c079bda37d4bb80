"""What the paper reproduction computes: its settings and the ``kind = "paper"`` reader.

Every field is SI unless it says dimensionless (V~, t~: eqs. 6 and 18). The
defaults are the pipeline's (``pipelines/batista_carlson_1998.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from calib.errors import InputError
from calib.laws import PAPER_PARAMETERS, FrictionParameters
from calib.paper.laws import II, LAWS, MODEL_I, MODEL_II, I  # noqa: F401

__all__ = [
    "BifurcationIISettings",
    "BifurcationISettings",
    "HysteresisSettings",
    "PaperSettings",
    "PhaseDiagramSettings",
    "PortraitSettings",
    "TraceSettings",
    "quick_settings",
    "read_paper_settings",
]


@dataclass(frozen=True)
class TraceSettings:
    """Fig. 3: traces at ``stiffness`` (N/m), drives at fractions of each model's V_c(up),
    run from a frozen film at rest for ``duration[model]`` (s)."""

    stiffness: float = 3.5e3
    drive_fractions: tuple[float, ...] = (0.6, 0.95)
    duration: dict[str, float] = field(default_factory=lambda: {I: 2000.0, II: 300.0})


@dataclass(frozen=True)
class PhaseDiagramSettings:
    """Fig. 4: ``count`` log-spaced stiffnesses from ``k_min`` to ``k_max_fraction`` k_max
    (N/m), the fast method; ramp-protocol points at ``ramp_stiffnesses`` (dimensionless
    step ``ramp_dv`` and dwell ``ramp_dwell``)."""

    k_min: float = 100.0
    count: int = 30
    k_max_fraction: float = 0.97
    ramp_stiffnesses: tuple[float, ...] = (700.0, 3.5e3, 35e3)
    ramp_dv: float = 1e-3
    ramp_dwell: float = 400.0


@dataclass(frozen=True)
class BifurcationISettings:
    """Fig. 5: model I ramps up and down over ``v_range`` (V~) in steps ``dv`` for each dwell."""

    stiffness: float = 3.5e3
    dwells: tuple[float, ...] = (5.0, 10.0, 25.0, 100.0, 400.0)
    v_range: tuple[float, float] = (0.275, 0.292)
    dv: float = 1e-4


@dataclass(frozen=True)
class BifurcationIISettings:
    """Fig. 6: model II ramps over ``v_range_fraction`` of V~_H at each stiffness, and the
    unstable cycle at ``unstable_cycles`` velocities strictly between V_H and V_c(up)."""

    stiffnesses: tuple[float, ...] = (35e3, 3.5e3)
    v_range_fraction: tuple[float, float] = (0.9, 1.12)
    dv: float = 1e-3
    dwell: float = 400.0
    unstable_cycles: int = 5


@dataclass(frozen=True)
class PortraitSettings:
    """Fig. 7: (theta, F) at ``stiffness``; velocities at ``positions`` in (V_H, V_c(up))."""

    stiffness: float = 35e3
    positions: tuple[float, ...] = (0.2, 0.5, 0.8)


@dataclass(frozen=True)
class HysteresisSettings:
    """Hysteresis width of model II at ``count`` log-spaced k from ``k_min`` to
    ``k_max_fraction`` k_max; V_c(up) to ``tolerance`` in V~."""

    k_min: float = 10.0
    count: int = 40
    k_max_fraction: float = 0.97
    tolerance: float = 1e-7


@dataclass(frozen=True)
class PaperSettings:
    """Everything the paper reproduction needs (SI unless a field says dimensionless)."""

    path: Path | None = None
    params: FrictionParameters = PAPER_PARAMETERS
    traces: TraceSettings = TraceSettings()
    phase_diagram: PhaseDiagramSettings = PhaseDiagramSettings()
    bifurcation_I: BifurcationISettings = BifurcationISettings()
    bifurcation_II: BifurcationIISettings = BifurcationIISettings()
    phase_portrait: PortraitSettings = PortraitSettings()
    hysteresis: HysteresisSettings = HysteresisSettings()
    out_dir: Path = Path("reports/batista_carlson_1998")
    dpi: int = 100

    kind: str = "paper"


def quick_settings(settings: PaperSettings) -> PaperSettings:
    """A reduced-grid copy of ``settings`` (fewer stiffnesses, dwells, cycles), for tests."""
    return replace(
        settings,
        traces=replace(settings.traces, duration={I: 600.0, II: 120.0}),
        phase_diagram=replace(settings.phase_diagram, count=5, ramp_stiffnesses=(3.5e3,)),
        bifurcation_I=replace(
            settings.bifurcation_I, dwells=(10.0, 400.0), v_range=(0.278, 0.29), dv=1e-3
        ),
        bifurcation_II=replace(settings.bifurcation_II, unstable_cycles=2),
        phase_portrait=replace(settings.phase_portrait, positions=(0.5,)),
        hysteresis=replace(settings.hysteresis, count=8, tolerance=1e-6),
    )


# ----------------------------------------------------------------------------------------
# the pipeline reader: every problem goes to the reader ``r`` (calib.pipeline), listed at once

_TABLE_KEYS = {
    "parameters": ("tau", "alpha", "load", "beta", "theta_m", "theta_M"),
    "traces": ("stiffness", "drive_fractions", "duration_I", "duration_II"),
    "phase_diagram": (
        "k_min",
        "count",
        "k_max_fraction",
        "ramp_stiffnesses",
        "ramp_dv",
        "ramp_dwell",
    ),
    "bifurcation_I": ("stiffness", "dwells", "v_range", "dv"),
    "bifurcation_II": ("stiffnesses", "v_range_fraction", "dv", "dwell", "unstable_cycles"),
    "phase_portrait": ("stiffness", "positions"),
    "hysteresis": ("k_min", "count", "k_max_fraction", "tolerance"),
    "output": ("dir", "dpi"),
}
_PARAMETER_KINDS = {
    "tau": "time",
    "alpha": "inverse_length",
    "load": "force",
    "beta": "viscous",
    "theta_m": "dimensionless",
    "theta_M": "dimensionless",
}


def read_paper_settings(r, doc: dict, path: Path) -> PaperSettings | None:
    """PaperSettings from a parsed ``kind = "paper"`` pipeline (problems go to ``r``)."""
    r.unknown(doc, ("kind", "description", *_TABLE_KEYS), "")
    t = {name: r.table(doc, name) for name in _TABLE_KEYS}
    for name, keys in _TABLE_KEYS.items():
        r.unknown(t[name], keys, f"[{name}]")
    params = _read_parameters(r, t["parameters"])
    parts = {
        "traces": _read_traces(r, t["traces"]),
        "phase_diagram": _read_phase_diagram(r, t["phase_diagram"]),
        "bifurcation_I": _read_bifurcation_I(r, t["bifurcation_I"]),
        "bifurcation_II": _read_bifurcation_II(r, t["bifurcation_II"]),
        "phase_portrait": _read_portrait(r, t["phase_portrait"]),
        "hysteresis": _read_hysteresis(r, t["hysteresis"]),
    }
    out_dir, dpi = _read_output(r, t["output"], path)
    if r.problems or params is None:
        return None
    return PaperSettings(path=path, params=params, out_dir=out_dir, dpi=dpi, **parts)


def _read_parameters(r, table: dict) -> FrictionParameters | None:
    values = {
        key: r.quantity(table, key, "[parameters]", kind, getattr(PAPER_PARAMETERS, key))
        for key, kind in _PARAMETER_KINDS.items()
    }
    if None in values.values():
        return None
    try:
        return FrictionParameters(**values)
    except InputError as exc:
        r.problem("[parameters]", str(exc))
        return None


def _read_traces(r, table: dict) -> TraceSettings:
    d, w = TraceSettings(), "[traces]"
    fractions = r.numbers(table, "drive_fractions", w, positive=True)
    return TraceSettings(
        stiffness=r.quantity(table, "stiffness", w, "stiffness", d.stiffness, positive=True),
        drive_fractions=tuple(fractions) if fractions else d.drive_fractions,
        duration={
            m: r.quantity(table, f"duration_{m}", w, "time", d.duration[m], positive=True)
            for m in LAWS
        },
    )


def _read_phase_diagram(r, table: dict) -> PhaseDiagramSettings:
    d, w = PhaseDiagramSettings(), "[phase_diagram]"
    ramp_ks = r.quantities(table, "ramp_stiffnesses", w, "stiffness", positive=True)
    return PhaseDiagramSettings(
        k_min=r.quantity(table, "k_min", w, "stiffness", d.k_min, positive=True),
        count=r.integer(table, "count", w, d.count, minimum=2),
        k_max_fraction=_fraction(r, table, "k_max_fraction", w, d.k_max_fraction),
        ramp_stiffnesses=tuple(ramp_ks) if ramp_ks is not None else d.ramp_stiffnesses,
        ramp_dv=r.number(table, "ramp_dv", w, d.ramp_dv, positive=True),
        ramp_dwell=r.number(table, "ramp_dwell", w, d.ramp_dwell, positive=True),
    )


def _read_bifurcation_I(r, table: dict) -> BifurcationISettings:
    d, w = BifurcationISettings(), "[bifurcation_I]"
    dwells = r.numbers(table, "dwells", w, positive=True)
    v_range = _increasing_pair(r, table, "v_range", w)
    return BifurcationISettings(
        stiffness=r.quantity(table, "stiffness", w, "stiffness", d.stiffness, positive=True),
        dwells=tuple(dwells) if dwells else d.dwells,
        v_range=v_range or d.v_range,
        dv=r.number(table, "dv", w, d.dv, positive=True),
    )


def _read_bifurcation_II(r, table: dict) -> BifurcationIISettings:
    d, w = BifurcationIISettings(), "[bifurcation_II]"
    ks = r.quantities(table, "stiffnesses", w, "stiffness", positive=True)
    v_frac = _increasing_pair(r, table, "v_range_fraction", w)
    return BifurcationIISettings(
        stiffnesses=tuple(ks) if ks else d.stiffnesses,
        v_range_fraction=v_frac or d.v_range_fraction,
        dv=r.number(table, "dv", w, d.dv, positive=True),
        dwell=r.number(table, "dwell", w, d.dwell, positive=True),
        unstable_cycles=r.integer(table, "unstable_cycles", w, d.unstable_cycles, minimum=0),
    )


def _read_portrait(r, table: dict) -> PortraitSettings:
    d, w = PortraitSettings(), "[phase_portrait]"
    positions = r.numbers(table, "positions", w, positive=True)
    if positions and not all(0 < p < 1 for p in positions):
        r.problem(f"{w} positions", f"expected numbers strictly between 0 and 1, got {positions!r}")
    return PortraitSettings(
        stiffness=r.quantity(table, "stiffness", w, "stiffness", d.stiffness, positive=True),
        positions=tuple(positions) if positions else d.positions,
    )


def _read_hysteresis(r, table: dict) -> HysteresisSettings:
    d, w = HysteresisSettings(), "[hysteresis]"
    return HysteresisSettings(
        k_min=r.quantity(table, "k_min", w, "stiffness", d.k_min, positive=True),
        count=r.integer(table, "count", w, d.count, minimum=2),
        k_max_fraction=_fraction(r, table, "k_max_fraction", w, d.k_max_fraction),
        tolerance=r.number(table, "tolerance", w, d.tolerance, positive=True),
    )


def _read_output(r, table: dict, path: Path) -> tuple[Path, int]:
    """[output] dir (default: reports/<pipeline stem> beside the pipelines folder) and dpi."""
    if "dir" in table:
        out_dir = r.path(table["dir"], "[output] dir", must_exist=False) or PaperSettings.out_dir
    else:
        out_dir = (path.resolve().parent.parent / "reports" / path.stem).resolve()
    return out_dir, r.integer(table, "dpi", "[output]", 100, minimum=30)


def _fraction(r, table, key, where, default):
    value = r.number(table, key, where, default, positive=True)
    if value is not None and not 0 < value < 1:
        r.problem(f"{where} {key}", f"expected a number in (0, 1), got {value!r}")
        return default
    return value


def _increasing_pair(r, table, key, where) -> tuple[float, float] | None:
    pair = r.numbers(table, key, where, positive=True, length=2)
    if pair and not pair[1] > pair[0]:
        r.problem(f"{where} {key}", f"expected [low, high] with high > low, got {pair!r}")
    return tuple(pair) if pair else None

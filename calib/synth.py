"""Synthetic SFA data from known parameters: critical-velocity tables, stop-start tables
and force traces, with a stated noise model and a seed.

Each generator returns a frozen dataclass holding the noise-free model values beside
the noisy ones, the parameters, the noise model and the seed; :func:`write` turns one
into a file in the formats of ``data/README.md`` whose header records all of them
(and the command that made it). Noise is drawn from
``numpy.random.default_rng(seed)``, never from global state: a given seed gives the
same file.

Drive specifications (``calib simulate --drive``, ``calib synth trace --drive``) are
read here too, by :func:`parse_drive`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from calib.errors import DataError, InputError
from calib.laws import FrictionParameters, get_law
from calib.simulation.protocols import DriveHistory

# ----------------------------------------------------------------------------------------
# drive specifications


def parse_drive(spec: str) -> DriveHistory:
    """A drive history from ``'V:duration,V:duration,...'`` or ``'@table.csv'``.

    Parameters
    ----------
    spec : str
        Comma-separated segments ``velocity:duration`` with units
        (``"0.2 um/s:300 s,0:60 s,0.2 um/s:300 s"``; a bare number is SI, ``0`` is a
        stop), or ``@PATH`` naming a CSV file with ``t`` and ``V`` columns (see
        :func:`read_drive_table`).

    Raises
    ------
    InputError
        Listing every segment that cannot be read.
    DataError
        For a table that cannot be read.
    """
    from calib.units import parse_quantity

    text = str(spec).strip()
    if text.startswith("@"):
        return read_drive_table(text[1:])
    if not text:
        raise InputError("--drive: empty drive specification (expected e.g. '0.2 um/s:300 s')")
    durations, velocities, problems = [], [], []
    for i, part in enumerate(text.split(","), start=1):
        part = part.strip()
        if part.count(":") != 1:
            problems.append(f"segment {i} {part!r}: expected 'velocity:duration'")
            continue
        v_text, d_text = (s.strip() for s in part.split(":"))
        try:
            v = parse_quantity(v_text, "velocity", name=f"segment {i} velocity")
            if not v >= 0:
                problems.append(f"segment {i} velocity: must be >= 0, got {v_text!r}")
        except InputError as exc:
            problems.append(str(exc))
            v = math.nan
        try:
            d = parse_quantity(d_text, "time", name=f"segment {i} duration")
            if not d > 0:
                problems.append(f"segment {i} duration: must be > 0, got {d_text!r}")
        except InputError as exc:
            problems.append(str(exc))
            d = math.nan
        velocities.append(v)
        durations.append(d)
    if problems:
        raise InputError(
            f"--drive {spec!r}: "
            + "; ".join(problems)
            + " (expected e.g. '0.2 um/s:300 s,0:60 s,0.4 um/s:300 s' or '@table.csv')"
        )
    return DriveHistory(tuple(durations), tuple(velocities))


_COLUMN_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*$")


def read_drive_table(path: str | PathLike) -> DriveHistory:
    """A drive from a CSV table of ``t [unit]`` and ``V [unit]`` columns, read as steps.

    ``V`` in a row holds from that row's ``t`` until the next row's; the last row's
    ``t`` is the end of the drive (its ``V`` is not used unless it equals the one
    before). ``#`` lines are skipped, other columns (e.g. ``F`` of a recorded trace)
    ignored, so a trace file serves as a drive table too. Columns without a unit are SI.
    """
    from calib.units import unit_factor

    where = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise DataError(where, ["no such file (given as --drive @FILE)"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(where, [f"cannot read the drive table ({exc})"]) from None
    body = [(n, line) for n, line in enumerate(lines, start=1) if line.strip()]
    body = [(n, line) for n, line in body if not line.lstrip().startswith("#")]
    if not body:
        raise DataError(where, ["no column line (expected e.g. 't [s], V [um/s]')"])
    col_no, col_line = body[0]
    delimiter = max((",", ";", "\t"), key=col_line.count)
    names = {}
    problems = []
    for j, cell in enumerate(col_line.split(delimiter)):
        m = _COLUMN_RE.match(cell)
        if m and m.group(1).lower() in ("t", "v"):
            names[m.group(1).lower()] = (j, (m.group(2) or "").strip())
    for need in ("t", "V"):
        if need.lower() not in names:
            problems.append(f"line {col_no}: no '{need} [unit]' column in {col_line.strip()!r}")
    if problems:
        raise DataError(where, problems)
    factors = {}
    for key, quantity in (("t", "time"), ("v", "velocity")):
        try:
            factors[key] = unit_factor(names[key][1], quantity)
        except InputError as exc:
            problems.append(f"line {col_no}, column {key}: {exc}")
    t, V = [], []
    for n, line in body[1:]:
        cells = line.split(delimiter)
        row = {}
        for key in ("t", "v"):
            j = names[key][0]
            try:
                row[key] = float(cells[j])
                if not math.isfinite(row[key]):
                    raise ValueError
            except (IndexError, ValueError):
                cell = cells[j].strip() if j < len(cells) else ""
                problems.append(f"line {n}, column {j + 1}: {cell!r} is not a finite number")
        if len(row) == 2:
            t.append(row["t"])
            V.append(row["v"])
    if problems:
        raise DataError(where, problems)
    t_si = np.asarray(t) * factors["t"][0] + factors["t"][1]
    v_si = np.asarray(V) * factors["v"][0] + factors["v"][1]
    if t_si.size < 2:
        problems.append("a drive table needs at least two rows (the last one gives the end time)")
    elif not (np.diff(t_si) > 0).all():
        problems.append("t must increase from row to row")
    if t_si.size and not (v_si >= 0).all():
        problems.append(f"V must be >= 0, got {float(v_si[np.argmin(v_si)])!r} m/s")
    if problems:
        raise DataError(where, problems)
    durations, velocities = [], []
    for i in range(t_si.size - 1):
        if velocities and v_si[i] == velocities[-1]:
            durations[-1] += float(t_si[i + 1] - t_si[i])
        else:
            durations.append(float(t_si[i + 1] - t_si[i]))
            velocities.append(float(v_si[i]))
    return DriveHistory(tuple(durations), tuple(velocities))


def describe_drive(drive: DriveHistory) -> str:
    """``'0.3 um/s:600 s,0:60 s,...'``: a drive history as a --drive specification."""
    return ",".join(
        f"{v * 1e6:.12g} um/s:{d:.12g} s" if v else f"0:{d:.12g} s"
        for v, d in zip(drive.velocities, drive.durations, strict=True)
    )


# ----------------------------------------------------------------------------------------
# seeds and headers


def resolve_seed(seed: int | None) -> int:
    """The seed to use: ``seed`` itself, or a fresh one from the OS (to be recorded)."""
    if seed is None:
        return int(np.random.SeedSequence().entropy % (2**63))
    seed = int(seed)
    if seed < 0:
        raise InputError(f"--seed: must be >= 0, got {seed}")
    return seed


def parameter_header(model: str, params: FrictionParameters) -> dict[str, str]:
    """Header entries for a model and its parameters, in readable units.

    Values are written to 12 significant digits (they read back to a relative 1e-12).
    A block mass of 0 (the overdamped limit) is recorded as ``regime = overdamped``,
    since a ``mass`` header must be > 0.
    """
    from calib.units import unit_factor

    law = get_law(model)
    out = {"model": law.name, "friction_law": law.equation}
    values = params.as_dict()
    for spec in law.specs:
        value = values[spec.name]
        if spec.name == "mass" and value <= 0:
            out["regime"] = "overdamped (block mass 0)"
            continue
        unit = spec.header_unit or spec.unit
        scale, _ = unit_factor(unit, spec.quantity) if unit else (1.0, 0.0)
        out[spec.name] = f"{value / scale:.12g} {unit}".strip()
    return out


# ----------------------------------------------------------------------------------------
# the three generators


@dataclass(frozen=True)
class SyntheticVcTable:
    """A synthetic critical-velocity table (SI).

    ``Vc`` = ``Vc_true`` (1 + ``noise`` z), z standard normal per row; ``Vc_err`` =
    ``noise`` ``Vc_true`` (the noise's own sigma; None when ``noise`` = 0).
    ``skipped`` lists the stiffnesses (N/m) without a transition (k >= k_max).
    """

    model: str
    params: FrictionParameters
    k: np.ndarray
    Vc: np.ndarray
    Vc_true: np.ndarray
    Vc_err: np.ndarray | None
    direction: tuple[str, ...]
    noise: float
    seed: int
    tolerance: float
    skipped: tuple[float, ...] = ()

    def header(self) -> dict[str, str]:
        out = parameter_header(self.model, self.params)
        out["noise"] = (
            f"relative Gaussian on Vc, sigma = {self.noise:g} Vc (Vc_err = sigma)"
            if self.noise
            else "none"
        )
        out["seed"] = str(self.seed)
        out["method"] = (
            "calib.analysis.phase.phase_point, method fast "
            f"(Vc_up to {self.tolerance * 1e6:.3g} um/s; Vc_down = Hopf point)"
        )
        return out


@dataclass(frozen=True)
class SyntheticStopStart:
    """A synthetic stop-start table (SI): ``spike`` = ``spike_true`` + ``noise`` z, not
    clipped (a measured spike is the difference of two noisy forces, so it may fall a
    little below 0, and a clipped noise would bias the small spikes and break the
    Gaussian likelihood); ``spike_err`` = ``noise`` (None if 0)."""

    model: str
    params: FrictionParameters
    k: float
    V: float
    stop_time: np.ndarray
    spike: np.ndarray
    spike_true: np.ndarray
    spike_err: np.ndarray | None
    steady_force: float
    noise: float
    seed: int

    def header(self) -> dict[str, str]:
        out = parameter_header(self.model, self.params)
        out["noise"] = (
            f"additive Gaussian on spike, sigma = {self.noise * 1e3:.6g} mN, not clipped "
            "(spike_err = sigma)"
            if self.noise
            else "none"
        )
        out["seed"] = str(self.seed)
        out["steady_force"] = f"{self.steady_force * 1e3:.12g} mN"
        out["method"] = "calib.simulation.protocols.stop_start (peak force after restart - F_ss)"
        return out


@dataclass(frozen=True)
class SyntheticTrace:
    """A synthetic force trace (SI): ``F`` = ``F_true`` + ``drift`` t + ``noise`` z."""

    model: str
    params: FrictionParameters
    k: float
    drive: DriveHistory
    start: str
    t: np.ndarray
    F: np.ndarray
    F_true: np.ndarray
    V: np.ndarray
    noise: float
    drift: float
    seed: int
    n_sticks: int
    warnings: tuple[str, ...] = field(default=())

    def header(self) -> dict[str, str]:
        out = parameter_header(self.model, self.params)
        out["start"] = self.start
        out["drive"] = describe_drive(self.drive)
        out["dt"] = f"{float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0:.6g} s"
        parts = []
        if self.noise:
            parts.append(f"additive Gaussian on F, sigma = {self.noise * 1e3:.6g} mN")
        if self.drift:
            parts.append(f"linear drift of F, {self.drift * 1e3:.6g} mN/s from t = 0")
        out["noise"] = "; ".join(parts) if parts else "none"
        out["seed"] = str(self.seed)
        return out


def synth_vc_table(
    model,
    params: FrictionParameters,
    stiffnesses,
    *,
    direction: str = "up",
    noise: float = 0.03,
    seed: int | None = None,
) -> SyntheticVcTable:
    """Critical velocities at each stiffness, with relative Gaussian noise.

    Parameters
    ----------
    model : str or FrictionLaw
    params : FrictionParameters
        Overdamped (mass 0).
    stiffnesses : sequence of float
        k, N/m.
    direction : {'up', 'down', 'both'}
        V_c(up) (raising V; the fast return-map value of
        :func:`calib.analysis.phase.phase_point`), V_c(down) (= V_H), or both
        (two rows per k, up first).
    noise : float
        Relative sigma of V_c (>= 0, < 0.3).
    seed : int or None
        For ``numpy.random.default_rng``; None draws a fresh one (recorded).

    Raises
    ------
    InputError
        For a bad argument, or when no stiffness has a transition (all k >= k_max).
    """
    from calib.analysis.phase import phase_point

    if direction not in ("up", "down", "both"):
        raise InputError(f"--direction: expected up, down or both, got {direction!r}")
    if not (math.isfinite(noise) and 0 <= noise < 0.3):
        raise InputError(f"--noise: relative noise must be in [0, 0.3), got {noise!r}")
    law = get_law(model)
    seed = resolve_seed(seed)
    dirs = ("up", "down") if direction == "both" else (direction,)
    ks, vcs, labels, skipped = [], [], [], []
    tolerance = math.nan
    for k in stiffnesses:
        point = phase_point(law, params, float(k), method="fast")
        tolerance = point.tolerance
        values = {"up": point.Vc_up, "down": point.Vc_down}
        if not all(values[d] > 0 for d in dirs):
            skipped.append(float(k))
            continue
        for d in dirs:
            ks.append(float(k))
            vcs.append(values[d])
            labels.append(d)
    if not ks:
        kmax = phase_point(law, params, float(stiffnesses[0])).k_max if len(stiffnesses) else 0
        raise InputError(
            f"--k: no stiffness has a transition (every k is at or above k_max = {kmax:.5g} N/m, "
            "where steady sliding is stable at every V); give smaller stiffnesses"
        )
    rng = np.random.default_rng(seed)
    true = np.asarray(vcs)
    observed = true * (1.0 + noise * rng.standard_normal(true.size))
    return SyntheticVcTable(
        model=law.name,
        params=params,
        k=np.asarray(ks),
        Vc=observed,
        Vc_true=true,
        Vc_err=noise * true if noise > 0 else None,
        direction=tuple(labels),
        noise=float(noise),
        seed=seed,
        tolerance=float(tolerance),
        skipped=tuple(skipped),
    )


def synth_stop_start(
    model,
    params: FrictionParameters,
    k: float,
    V: float,
    stop_times,
    *,
    noise: float = 0.0,
    seed: int | None = None,
) -> SyntheticStopStart:
    """Stiction spikes after stops of given durations, with additive Gaussian noise.

    Parameters
    ----------
    k : float
        Stiffness, N/m.
    V : float
        Sliding velocity before and after each stop, m/s (> 0).
    stop_times : sequence of float
        Stop durations, s (> 0).
    noise : float
        Sigma of the additive noise on each spike, N (>= 0).
    """
    from calib.simulation.protocols import stop_start

    problems = []
    if not (math.isfinite(V) and V > 0):
        problems.append(f"--V: sliding velocity must be > 0, got {V!r} m/s")
    stop_times = np.asarray(stop_times, float)
    if stop_times.size == 0 or not (np.isfinite(stop_times) & (stop_times > 0)).all():
        problems.append(f"--stop-times: need positive durations, got {stop_times.tolist()}")
    if not (math.isfinite(noise) and noise >= 0):
        problems.append(f"--noise: force noise must be >= 0 (N), got {noise!r}")
    if problems:
        raise InputError("; ".join(problems))
    law = get_law(model)
    seed = resolve_seed(seed)
    result = stop_start(law, params, float(k), float(V), stop_times)
    rng = np.random.default_rng(seed)
    true = np.asarray(result.spike, float)
    observed = true + noise * rng.standard_normal(true.size)
    return SyntheticStopStart(
        model=law.name,
        params=params,
        k=float(k),
        V=float(V),
        stop_time=stop_times,
        spike=observed,
        spike_true=true,
        spike_err=np.full(true.size, noise) if noise > 0 else None,
        steady_force=float(result.steady_force),
        noise=float(noise),
        seed=seed,
    )


def sample_times(n: int, dt: float) -> np.ndarray:
    """``n`` sample times ``i dt``, s, each the float nearest to the exact decimal
    multiple of ``dt`` as written (``repr``): 3 x 0.1 gives 0.3, not the
    0.30000000000000004 of ``3 * 0.1``, so the times are written as they were meant."""
    from fractions import Fraction

    step = Fraction(repr(float(dt)))
    p, q = step.numerator, step.denominator
    if n * p < 2**53 and q < 2**53:
        # exact integers, one correctly rounded division each
        return (np.arange(n, dtype=np.int64) * p).astype(np.float64) / float(q)
    return np.arange(n) * dt


def default_sample_interval(total_time: float, max_rows: int = 10_000) -> float:
    """The smallest 'round' interval (1, 2 or 5 times a power of ten, s) giving at most
    ``max_rows`` samples over ``total_time``."""
    target = total_time / max_rows
    exponent = math.floor(math.log10(target))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        dt = mantissa * 10.0**exponent
        if dt >= target * (1 - 1e-12):
            return float(f"{dt:.12g}")
    return 10.0 ** (exponent + 1)


def synth_trace(
    model,
    params: FrictionParameters,
    k: float,
    drive: DriveHistory,
    *,
    dt: float | None = None,
    noise: float = 0.0,
    drift: float = 0.0,
    start: str = "rest",
    seed: int | None = None,
) -> SyntheticTrace:
    """A force trace under a drive history, with additive noise and a linear drift.

    Parameters
    ----------
    k : float
        Stiffness, N/m.
    drive : DriveHistory
    dt : float or None
        Sample interval, s (default: :func:`default_sample_interval`).
    noise : float
        Sigma of additive Gaussian force noise, N (>= 0).
    drift : float
        Rate of a slow linear drift of the measured force, N/s (any sign).
    start : {'rest', 'steady'}
        Frozen film at rest with a relaxed spring, or steady sliding at the first V.
    """
    import warnings

    from calib.simulation.protocols import simulate

    problems = []
    if dt is not None and not (math.isfinite(dt) and 0 < dt < drive.total_time):
        problems.append(f"--dt: must be > 0 and shorter than the drive, got {dt!r} s")
    if not (math.isfinite(noise) and noise >= 0):
        problems.append(f"--noise: force noise must be >= 0 (N), got {noise!r}")
    if not math.isfinite(drift):
        problems.append(f"--drift: must be a finite rate (N/s), got {drift!r}")
    if start not in ("rest", "steady"):
        problems.append(f"--start: expected rest or steady, got {start!r}")
    if problems:
        raise InputError("; ".join(problems))
    if dt is None:
        dt = default_sample_interval(drive.total_time)
    if drive.total_time / dt > 5e6:
        raise InputError(
            f"--dt: {dt:g} s over {drive.total_time:g} s gives more than 5e6 samples; "
            "use a larger --dt"
        )
    law = get_law(model)
    seed = resolve_seed(seed)
    n = math.floor(drive.total_time / dt * (1 + 1e-12)) + 1
    times = sample_times(n, dt)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = simulate(law, params, float(k), drive, start=start, sample_times=times)
    rng = np.random.default_rng(seed)
    F = traj.F + drift * traj.t
    if noise > 0:
        F = F + noise * rng.standard_normal(F.size)
    return SyntheticTrace(
        model=law.name,
        params=params,
        k=float(k),
        drive=drive,
        start=start,
        t=traj.t,
        F=F,
        F_true=traj.F,
        V=traj.drive_velocity,
        noise=float(noise),
        drift=float(drift),
        seed=seed,
        n_sticks=sum(1 for e in traj.events if e[1] == "stick"),
        warnings=tuple(dict.fromkeys([*traj.warnings, *(str(w.message) for w in caught)])),
    )


# ----------------------------------------------------------------------------------------
# files


def write(
    path: str | PathLike,
    result: SyntheticVcTable | SyntheticStopStart | SyntheticTrace,
    *,
    command: str,
    source: str = "synthetic: calib synth",
    lubricant: str | None = None,
    temperature: str | None = None,
) -> Path:
    """Write a synthetic data set; its header records the parameters, the noise model,
    the seed, ``command`` and ``source`` (the first line says the file is synthetic).

    Units: k in N/m, V and Vc in um/s, F and spikes in mN, times in s.
    """
    from calib.io import write_stop_start, write_trace, write_vc_table

    header: dict[str, str] = {"source": source}
    if lubricant:
        header["lubricant"] = lubricant
    if temperature:
        header["temperature"] = temperature
    header.update(result.header())
    header["command"] = command
    comments = ["SYNTHETIC DATA (not measured): made by calib from the model and parameters below"]
    if isinstance(result, SyntheticVcTable):
        if result.skipped:
            comments.append(
                "stiffnesses without a transition (k >= k_max), left out: "
                + ", ".join(f"{k:.6g} N/m" for k in result.skipped)
            )
        return write_vc_table(
            path,
            result.k,
            result.Vc,
            result.Vc_err,
            list(result.direction),
            header=header,
            units={"k": "N/m", "Vc": "um/s", "Vc_err": "um/s"},
            comments=comments,
        )
    if isinstance(result, SyntheticStopStart):
        return write_stop_start(
            path,
            result.stop_time,
            result.spike,
            result.spike_err,
            k=result.k,
            V=result.V,
            header=header,
            units={"stop_time": "s", "spike": "mN", "spike_err": "mN", "V": "um/s", "k": "N/m"},
            comments=comments,
        )
    return write_trace(
        path,
        result.t,
        result.F,
        result.V,
        k=result.k,
        header=header,
        units={"t": "s", "F": "mN", "V": "um/s", "k": "N/m"},
        comments=comments,
    )

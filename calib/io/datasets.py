"""The validated, read-only data sets that readers return.

All arrays are SI float64 (text columns: numpy arrays of ``str``) and read-only
(``arr.flags.writeable`` is False); a data set is a frozen dataclass, so what a
loader checked stays true.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class HeaderValue:
    """One ``# key = value`` header line.

    Attributes
    ----------
    key : str
        The key as written.
    raw : str
        The value text as written (e.g. ``"100 +- 5 mN"``).
    value : float or str
        SI value for the keys of :func:`calib.io.formats.header_quantities`, else the text.
    error : float or None
        SI error (the ``+-`` part), ``None`` when none is written or the value is text.
    unit : str or None
        The SI unit of ``value`` and ``error`` (``""`` for a pure number, ``None`` for text).
    line : int
        1-based line number in the file (0 for a value read from a binary file's header).
    """

    key: str
    raw: str
    value: float | str
    error: float | None
    unit: str | None
    line: int

    @property
    def is_text(self) -> bool:
        return self.unit is None


@dataclass(frozen=True)
class ColumnSource:
    """Where one field of a data set came from, and in which unit it was read.

    Attributes
    ----------
    field : str
        The canonical name of the field (``"Vc"``, ``"load_point_displacement"``...).
    column : str or None
        The column (or binary channel) as written in the file; ``None`` when the field
        does not come from a column (from the header, derived, or a default).
    position : int or None
        1-based column (channel) number, ``None`` as for ``column``.
    unit : str
        The unit the numbers were read in (``""`` for a pure number or a text field).
    unit_assumed : bool
        True when the file gives no unit and ``unit`` is the default calib assumed.
    how : str
        ``"column"``, ``"mapped"`` (by a ``columns=`` mapping), ``"header"``,
        ``"derived"`` or ``"default"``.
    note : str
        How a derived or default field was obtained, or what the mapping said.
    """

    field: str
    column: str | None
    position: int | None
    unit: str
    unit_assumed: bool = False
    how: str = "column"
    note: str = ""


@dataclass(frozen=True)
class FileInfo:
    """Where a data set came from and what was recognised in the file.

    Attributes
    ----------
    path : str
        The file as given.
    sha256 : str
        Hex digest of the file's bytes.
    kind : str
        ``"vc_table"``, ``"stop_start"``, ``"trace"`` or ``"friction_record"``.
    n_rows : int
        Number of data rows.
    header : Mapping[str, HeaderValue]
        Header values by key (read-only mapping), in file order.
    comments : tuple of str
        Free-text comment lines (``#`` lines that are not ``key = value``), without ``#``.
    columns : Mapping[str, str]
        Canonical column name -> unit as written (``""`` when the column has no unit).
    column_names : tuple of str
        The column line's entries as written, by position (a column's position is its
        index + 1; ``""`` where no channel has the position, an unused xlook slot).
    delimiter : str
        ``","``, ``";"`` or a tab.
    warnings : tuple of str
        Things that were accepted but deserve a look (e.g. a column without a unit).
    format : str
        Name of the reader that read the file (see :mod:`calib.io.readers`).
    column_sources : Mapping[str, ColumnSource]
        Field -> where it came from and the unit assumed, for every field of the data set.
    left_out : tuple of int
        The data rows (1-based; records of a binary file) of the file that were left out
        because they cannot be used (a friction record's rows with normal stress <= 0,
        a repeated or out-of-order time, no reading); each reason is in ``warnings``.
    """

    path: str
    sha256: str
    kind: str
    n_rows: int
    header: Mapping[str, HeaderValue]
    comments: tuple[str, ...]
    columns: Mapping[str, str]
    column_names: tuple[str, ...]
    delimiter: str
    warnings: tuple[str, ...]
    format: str = "calib-csv"
    column_sources: Mapping[str, ColumnSource] = field(default_factory=dict)
    left_out: tuple[int, ...] = ()


class _DataSet:
    """Shared accessors of the three data sets (each has an ``info`` field)."""

    kind: ClassVar[str]
    #: canonical column names held as array fields, in output order
    _fields: ClassVar[tuple[str, ...]]
    info: FileInfo

    @property
    def path(self) -> str:
        return self.info.path

    @property
    def sha256(self) -> str:
        return self.info.sha256

    @property
    def header(self) -> Mapping[str, HeaderValue]:
        return self.info.header

    @property
    def warnings(self) -> tuple[str, ...]:
        return self.info.warnings

    @property
    def n_rows(self) -> int:
        return self.info.n_rows

    def arrays(self) -> dict[str, np.ndarray]:
        """Canonical column name -> SI array, for every column present (``None`` ones skipped)."""
        out = {}
        for name in self._fields:
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        return out

    def header_value(self, key: str, default: float | str | None = None) -> float | str | None:
        """The SI value of header ``key``, or ``default`` when the file has none."""
        hv = self.info.header.get(key)
        return default if hv is None else hv.value


@dataclass(frozen=True)
class VcTable(_DataSet):
    """A critical-velocity table: the drive velocity V_c at which steady sliding gives way
    to stick-slip, at each spring stiffness k.

    Attributes
    ----------
    info : FileInfo
    k : ndarray
        Spring stiffness, N/m (> 0).
    Vc : ndarray
        Critical velocity, m/s (> 0).
    Vc_err : ndarray or None
        One-sigma error of ``Vc``, m/s (> 0).
    direction : ndarray of str
        ``"up"`` (velocity increased until stick-slip stopped, V_c(up)) or ``"down"``;
        ``"up"`` when the file has no direction column.
    lubricant : ndarray of str or None
        Per-row lubricant, for files that hold several series.
    temperature : ndarray or None
        Per-row temperature, K.
    Vc_lo, Vc_hi : ndarray or None
        The bracket of an interval-censored V_c, m/s: the transition lies in
        (``Vc_lo``, ``Vc_hi``] (``0 <= Vc_lo < Vc_hi``). From a stepped trace these are
        the two drive velocities on either side of the change. Both or neither; when
        the file has no ``Vc`` column, ``Vc`` is the bracket's midpoint and ``Vc_err``
        its uniform error (Vc_hi - Vc_lo)/sqrt(12).
    """

    kind: ClassVar[str] = "vc_table"
    _fields: ClassVar[tuple[str, ...]] = (
        "k",
        "Vc",
        "Vc_err",
        "Vc_lo",
        "Vc_hi",
        "direction",
        "lubricant",
        "temperature",
    )

    info: FileInfo = field(repr=False)
    k: np.ndarray
    Vc: np.ndarray
    Vc_err: np.ndarray | None
    direction: np.ndarray
    lubricant: np.ndarray | None = None
    temperature: np.ndarray | None = None
    Vc_lo: np.ndarray | None = None
    Vc_hi: np.ndarray | None = None

    @property
    def censored(self) -> bool:
        """Whether the rows carry a bracket (Vc_lo, Vc_hi]."""
        return self.Vc_lo is not None

    def select(self, direction: str) -> np.ndarray:
        """Boolean mask of the rows measured in ``direction`` (``"up"`` or ``"down"``)."""
        return self.direction == direction


@dataclass(frozen=True)
class StopStartTable(_DataSet):
    """A stop-start table: the static-friction spike after the drive stood still for
    ``stop_time``, measured as height above the steady sliding force.

    Attributes
    ----------
    info : FileInfo
    stop_time : ndarray
        How long the drive was stopped, s (> 0).
    spike : ndarray
        Spike height above the steady sliding force, N. A spike is the difference of
        two noisy forces, so values a little below 0 are measurements (the loader
        warns about values more than 3 spike_err below 0, or below 0 at all when
        there is no spike_err).
    spike_err : ndarray or None
        One-sigma error of ``spike``, N (> 0).
    k : ndarray
        Spring stiffness per row, N/m (from a column, or the header value repeated).
    V : ndarray
        Sliding velocity before and after the stop per row, m/s (column or header).
    lubricant : ndarray of str or None
    temperature : ndarray or None
        K.
    """

    kind: ClassVar[str] = "stop_start"
    _fields: ClassVar[tuple[str, ...]] = (
        "stop_time",
        "spike",
        "spike_err",
        "k",
        "V",
        "lubricant",
        "temperature",
    )

    info: FileInfo = field(repr=False)
    stop_time: np.ndarray
    spike: np.ndarray
    spike_err: np.ndarray | None
    k: np.ndarray
    V: np.ndarray
    lubricant: np.ndarray | None = None
    temperature: np.ndarray | None = None


@dataclass(frozen=True)
class Trace(_DataSet):
    """A force trace: the spring force F(t) while the drive moves at V(t).

    Attributes
    ----------
    info : FileInfo
    t : ndarray
        Time, s (strictly increasing).
    F : ndarray
        Spring force, N.
    V : ndarray
        Drive velocity at time t, m/s (>= 0; 0 while the drive is stopped).
    k : float
        Spring stiffness, N/m (from the header).
    """

    kind: ClassVar[str] = "trace"
    _fields: ClassVar[tuple[str, ...]] = ("t", "F", "V")

    info: FileInfo = field(repr=False)
    t: np.ndarray
    F: np.ndarray
    V: np.ndarray
    k: float


@dataclass(frozen=True)
class FrictionRecord(_DataSet):
    """A friction record: friction against time and load-point displacement, as rock,
    gouge and SFA labs record velocity steps and slide-hold-slide tests.

    All arrays SI and read-only, one value per sample.

    Attributes
    ----------
    info : FileInfo
        ``info.column_sources`` says, for every field, the column it came from and the
        unit assumed, or how it was derived.
    t : ndarray
        Time, s (strictly increasing; gaps allowed).
    load_point_displacement : ndarray
        Load-point displacement, m. When the file gives only a velocity, the cumulative
        trapezoid integral of it from 0 at the first sample.
    load_point_velocity : ndarray
        Load-point velocity, m/s. When the file gives only a displacement, the slope of
        the piecewise-linear fit of :func:`calib.io.segments.detect_segments` (constant
        over each segment).
    mu : ndarray
        Friction coefficient (shear stress over normal stress).
    normal_stress : ndarray or None
        Normal stress, Pa (a column, or the ``normal_stress`` header repeated).
    layer_thickness : ndarray or None
        Layer (gouge) thickness, m.
    shear_stress : ndarray or None
        Shear stress, Pa, when the file gives it.
    """

    kind: ClassVar[str] = "friction_record"
    _fields: ClassVar[tuple[str, ...]] = (
        "t",
        "load_point_displacement",
        "load_point_velocity",
        "mu",
        "shear_stress",
        "normal_stress",
        "layer_thickness",
    )

    info: FileInfo = field(repr=False)
    t: np.ndarray
    load_point_displacement: np.ndarray
    load_point_velocity: np.ndarray
    mu: np.ndarray
    normal_stress: np.ndarray | None = None
    layer_thickness: np.ndarray | None = None
    shear_stress: np.ndarray | None = None

    @property
    def k(self) -> float | None:
        """Machine stiffness over normal stress, 1/m, from the ``k`` header (or None)."""
        value = self.header_value("k")
        return None if value is None else float(value)

    @property
    def sources(self) -> Mapping[str, ColumnSource]:
        """Field -> where it came from (same as ``info.column_sources``)."""
        return self.info.column_sources


DataSet = VcTable | StopStartTable | Trace | FrictionRecord


@dataclass(frozen=True)
class Experiment:
    """Several files of one experiment, read together.

    Attributes
    ----------
    vc_tables, stop_start_tables, traces, friction_records : tuple
        The data sets of each kind, in the order given.
    metadata : Mapping[str, HeaderValue]
        Merged header: for each key, the value of the first file that has it. Files
        that disagree on ``load``, ``beta``, ``theta_M`` or ``theta_m`` beyond their
        errors are an error; other disagreements are a warning.
    warnings : tuple of str
        The files' warnings (prefixed with the path) and the merge warnings.
    """

    vc_tables: tuple[VcTable, ...]
    stop_start_tables: tuple[StopStartTable, ...]
    traces: tuple[Trace, ...]
    metadata: Mapping[str, HeaderValue]
    warnings: tuple[str, ...]
    friction_records: tuple[FrictionRecord, ...] = ()

    @property
    def datasets(self) -> tuple[DataSet, ...]:
        """Every data set, tables first."""
        return self.vc_tables + self.stop_start_tables + self.traces + self.friction_records

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(d.path for d in self.datasets)

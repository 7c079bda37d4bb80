"""What the data formats contain: kinds, columns, header keys and their quantities.

This module is pure description (no I/O); the readers of :mod:`calib.io.readers`
read files against it and :mod:`calib.io.writers` writes them. ``data/README.md``
documents the same formats for people.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

#: the kinds of data set, in the order in which they are recognised
KINDS = ("vc_table", "stop_start", "trace", "friction_record")

#: what each kind is, for messages and ``calib inspect``
KIND_TITLES = {
    "vc_table": "critical-velocity table",
    "stop_start": "stop-start table",
    "trace": "force trace",
    "friction_record": "friction record (velocity steps / slide-hold-slide)",
}

#: physical quantity (a key of :data:`calib.units.SI_UNITS`) of the header keys that
#: describe the experiment (not a law's parameters: those come from the laws, see
#: :func:`header_quantities`); any other key is kept as text
EXPERIMENT_HEADER_QUANTITIES = {
    "k": "stiffness",
    "V": "velocity",
    "temperature": "temperature",
}

#: header quantities that differ, or exist only, in one kind of file. A friction
#: record's ``k`` is the machine stiffness over the normal stress (1/length), as in
#: rate-and-state fits
KIND_HEADER_QUANTITIES = {
    "friction_record": {
        "k": "inverse_length",
        "normal_stress": "pressure",
        "layer_thickness": "length",
        "dt": "time",
    },
}

#: the observable (:mod:`calib.observables`) that reads each kind of file: the laws that
#: predict it declare the parameters such a file's header may state
KIND_OBSERVABLES = {
    "vc_table": "critical_velocity",
    "stop_start": "stop_start",
    "trace": "trace",
    "friction_record": "friction_record",
}

#: header keys that are text by definition (any unknown key is text too, with a warning)
HEADER_TEXT_KEYS = ("lubricant", "source", "kind")
#: text keys calib itself writes (provenance) or that labs commonly write: kept as text
#: without a warning
PROVENANCE_KEYS = frozenset(
    {
        "model",
        "friction_law",
        "regime",
        "seed",
        "noise",
        "method",
        "command",
        "drive",
        "start",
        "dt",
        "steady_force",
        "sha256",
        "trace",
        "trace_sha256",
        "trace_source",
        "material",
        "sample",
        "experiment",
        "machine",
        "operator",
        "date",
        "title",
        "notes",
        "law",
        "states",
        "protocol",
        "swp",
        "nrec",
        "dtime",
        "license",
        "citation",
        # a record reduced from a raw file (calib.io.reduce)
        "raw_file",
        "raw_sha256",
        "recipe",
        "recipe_file",
        "recipe_format",
        "recipe_precision",
        "recipe_sha256",
    }
)

#: header keys whose value must be > 0 (SI); beta, the thetas, a mass and radiation
#: damping must be >= 0 (a mass of 0 is the quasi-static or overdamped slider)
HEADER_POSITIVE = frozenset(
    {
        "load",
        "k",
        "V",
        "temperature",
        "tau",
        "alpha",
        "normal_stress",
        "v0",
        "layer_thickness",
        "Dc",
        "Dc2",
        "dt",
    }
)
HEADER_NONNEGATIVE = frozenset({"beta", "theta_M", "theta_m", "mass", "eta"})

#: what each header key is, as an example of how to write it (for did-you-mean messages)
HEADER_EXAMPLES = {
    "load": "100 mN",
    "beta": "6e4 N*s/m",
    "theta_M": "1",
    "theta_m": "0",
    "k": "3.5 kN/m",
    "V": "1 um/s",
    "temperature": "17 degC",
    "mass": "1 g",
    "tau": "2 s",
    "alpha": "1 1/um",
    "normal_stress": "30 MPa",
    "v0": "1 um/s",
    "layer_thickness": "3 mm",
    "lubricant": "hexadecane",
}

#: common names of header keys -> the key calib knows (suggested, never silently used)
HEADER_SYNONYMS = {
    "t": "temperature",
    "temp": "temperature",
    "temperature_c": "temperature",
    "sigma": "load",
    "normal_load": "load",
    "force": "load",
    "viscosity": "beta",
    "stiffness": "k",
    "spring_constant": "k",
    "velocity": "V",
    "speed": "V",
    "melting_length": "alpha",
    "healing_time": "tau",
    "lube": "lubricant",
    "liquid": "lubricant",
    "sigma_n": "normal_stress",
    "sn": "normal_stress",
    "normal": "normal_stress",
    "thickness": "layer_thickness",
}


def _law_quantities(observable: str | None) -> dict[str, str]:
    """Parameter name -> quantity of every registered law that predicts ``observable``
    (every law of the healing-melting family's kinds when None, as before a kind is
    known)."""
    from calib.laws import available_laws, get_law

    out: dict[str, str] = {}
    for name in available_laws():
        law = get_law(name)
        if observable is None and law.supports("friction_record"):
            continue
        if observable is not None and not law.supports(observable):
            continue
        for spec in law.specs:
            out.setdefault(spec.name, spec.quantity)
    return out


def header_quantities(kind: str | None) -> dict[str, str]:
    """Header key -> quantity for files of ``kind`` (``None``: the common keys).

    A header may state any parameter of a law that predicts what the file holds (its
    quantity from the law's :class:`~calib.laws.ParameterSpec`), and the experiment's
    own keys (stiffness, speed, temperature...).
    """
    out = _law_quantities(KIND_OBSERVABLES.get(kind) if kind else None)
    out.update(EXPERIMENT_HEADER_QUANTITIES)
    out.update(KIND_HEADER_QUANTITIES.get(kind or "", {}))
    return out


def any_header_keys() -> set[str]:
    """Every header key that is known in a file of some kind (before its kind is known)."""
    out: set[str] = set()
    for kind in (None, *KIND_OBSERVABLES):
        out |= known_header_keys(kind)
    return out


def known_header_keys(kind: str | None) -> set[str]:
    """Every header key that is not 'unknown' in a file of ``kind``."""
    return set(header_quantities(kind)) | set(HEADER_TEXT_KEYS) | set(PROVENANCE_KEYS)


@dataclass(frozen=True)
class ColumnSpec:
    """One column a data file may hold.

    Attributes
    ----------
    name : str
        Canonical name (as in the file; matched case-insensitively).
    quantity : str or None
        Key of :data:`calib.units.SI_UNITS`, or ``None`` for a text column.
    check : str
        ``"positive"`` (> 0), ``"nonnegative"`` (>= 0), ``"finite"`` or ``"text"``.
    """

    name: str
    quantity: str | None
    check: str

    @property
    def is_text(self) -> bool:
        return self.quantity is None


#: every column name calib knows (canonical spelling)
COLUMNS = {
    c.name: c
    for c in (
        ColumnSpec("k", "stiffness", "positive"),
        ColumnSpec("Vc", "velocity", "positive"),
        ColumnSpec("Vc_err", "velocity", "positive"),
        # the bracket of an interval-censored V_c: Vc_lo < V_c <= Vc_hi
        ColumnSpec("Vc_lo", "velocity", "nonnegative"),
        ColumnSpec("Vc_hi", "velocity", "positive"),
        ColumnSpec("direction", None, "text"),
        ColumnSpec("lubricant", None, "text"),
        ColumnSpec("temperature", "temperature", "positive"),
        ColumnSpec("stop_time", "time", "positive"),
        # a spike is the difference of two noisy forces: a little below 0 is a measurement
        ColumnSpec("spike", "force", "finite"),
        ColumnSpec("spike_err", "force", "positive"),
        ColumnSpec("t", "time", "finite"),
        ColumnSpec("F", "force", "finite"),
        # V is the sliding velocity of a stop-start row (> 0) or the drive velocity of
        # a trace (>= 0: the drive stops in a stop-start run); the loader adjusts
        ColumnSpec("V", "velocity", "positive"),
        # friction records (rock and gouge labs, SFA): SI m, m/s, Pa
        ColumnSpec("load_point_displacement", "length", "finite"),
        ColumnSpec("load_point_velocity", "velocity", "finite"),
        ColumnSpec("mu", "dimensionless", "finite"),
        ColumnSpec("shear_stress", "pressure", "finite"),
        ColumnSpec("normal_stress", "pressure", "positive"),
        ColumnSpec("layer_thickness", "length", "positive"),
    )
}

#: the fields of a friction record, in output order
RECORD_FIELDS = (
    "t",
    "load_point_displacement",
    "load_point_velocity",
    "mu",
    "shear_stress",
    "normal_stress",
    "layer_thickness",
)


def normalise_name(name: str) -> str:
    """Lower case, with spaces, hyphens and dots as underscores: how names are compared."""
    return re.sub(r"[\s\-.]+", "_", name.strip().strip("\"'").lower()).strip("_")


#: case-insensitive lookup of a column name -> canonical name
COLUMN_ALIASES = {name.lower(): name for name in COLUMNS}

#: names that lab exports give the columns of a friction record (normalised, see
#: :func:`normalise_name`) -> canonical name. They are accepted as they are.
RECORD_ALIASES = {
    **{a: "t" for a in ("time", "t", "time_s", "elapsed_time", "sec", "seconds")},
    **{
        a: "load_point_displacement"
        for a in (
            "displ",
            "disp",
            "lp_disp",
            "lpdisp",
            "lp_displ",
            "lp_displacement",
            "load_point_disp",
            "load_point_displ",
            "load_point_displacement",
            "loadpoint_displacement",
            "displacement",
            "shear_displacement",
            "shear_disp",
            "slip",
        )
    },
    **{
        a: "load_point_velocity"
        for a in (
            "velocity",
            "vel",
            "lp_vel",
            "lp_velocity",
            "v_lp",
            "vlp",
            "load_point_velocity",
            "loadpoint_velocity",
            "shear_velocity",
            "slip_velocity",
        )
    },
    **{
        a: "mu"
        for a in (
            "mu",
            "friction",
            "friction_coefficient",
            "coefficient_of_friction",
            "friction_coef",
            "fric",
            "cof",
            "fric_coef",
        )
    },
    **{a: "shear_stress" for a in ("shr_stress", "shear_stress", "tau", "shear", "shr")},
    **{
        a: "normal_stress"
        for a in (
            "nor_stress",
            "normal_stress",
            "effective_normal_stress",
            "eff_normal_stress",
            "eff_nor_stress",
            "sigma_n",
            "sigman",
            "sigma_eff",
            "norm_stress",
            "normal",
            "sn",
        )
    },
    **{
        a: "layer_thickness"
        for a in ("layer_thickness", "thickness", "layer_thick", "lt", "gouge_thickness", "h")
    },
}

#: short names accepted as keys of a ``columns=`` mapping (``--columns``), besides the
#: canonical names
MAPPING_KEYS = {
    "t": "t",
    "time": "t",
    "disp": "load_point_displacement",
    "displacement": "load_point_displacement",
    "lp_disp": "load_point_displacement",
    "vel": "load_point_velocity",
    "velocity": "load_point_velocity",
    "lp_vel": "load_point_velocity",
    "v_lp": "load_point_velocity",
    "mu": "mu",
    "friction": "mu",
    "tau": "shear_stress",
    "shear": "shear_stress",
    "sigma_n": "normal_stress",
    "normal": "normal_stress",
    "thickness": "layer_thickness",
    "h": "layer_thickness",
}

#: common names of calib's columns that are suggested (did you mean ...?), never
#: silently used: a table column is what the file says it is
COLUMN_SYNONYMS = {
    **{
        a: "Vc_err"
        for a in (
            "dvc",
            "d_vc",
            "vc_error",
            "vc_std",
            "vc_sd",
            "vc_sigma",
            "sigma_vc",
            "err_vc",
            "error_vc",
            "vcerr",
            "vc_unc",
            "u_vc",
            "delta_vc",
        )
    },
    **{a: "Vc" for a in ("v_c", "vcrit", "v_crit", "critical_velocity", "vc_up", "vc_down")},
    **{a: "k" for a in ("stiffness", "spring_constant", "kspring", "k_spring", "spring")},
    **{
        a: "stop_time"
        for a in ("hold_time", "wait_time", "stop", "t_stop", "tw", "t_w", "hold", "t_hold")
    },
    **{
        a: "spike"
        for a in ("peak", "static_peak", "stiction", "df", "delta_f", "spike_height", "dF")
    },
    **{a: "spike_err" for a in ("dspike", "spike_error", "sigma_spike", "spike_sd", "spike_std")},
    **{a: "F" for a in ("force", "f_spring", "spring_force", "friction_force")},
    **{a: "V" for a in ("drive_velocity", "v_drive", "drive")},
    **{a: "direction" for a in ("dir", "sweep")},
    **{a: "temperature" for a in ("temp", "t_c", "temp_c")},
    **{a: "lubricant" for a in ("lube", "liquid", "fluid")},
}

#: per kind: required columns, optional columns, header keys that may stand in for a column
REQUIRED = {
    "vc_table": ("k", "Vc"),
    "stop_start": ("stop_time", "spike"),
    "trace": ("t", "F", "V"),
    # plus (load_point_displacement or load_point_velocity) and (mu or shear_stress):
    # checked by the record builder
    "friction_record": ("t",),
}
OPTIONAL = {
    "vc_table": ("Vc_err", "Vc_lo", "Vc_hi", "direction", "lubricant", "temperature"),
    "stop_start": ("spike_err", "k", "V", "lubricant", "temperature"),
    "trace": (),
    "friction_record": RECORD_FIELDS[1:],
}
#: per kind: header keys needed (as a column or in the header, for stop_start; in the
#: header, for trace)
FROM_HEADER = {
    "vc_table": (),
    "stop_start": ("k", "V"),
    "trace": ("k",),
    "friction_record": (),
}

#: values of the direction column: the sweep in which V_c was found
DIRECTIONS = ("up", "down")

#: errors columns and the column they belong to
ERROR_COLUMNS = {"Vc_err": "Vc", "spike_err": "spike"}

#: example column lines, for messages
EXAMPLES = {
    "vc_table": "k [kN/m], Vc [um/s], Vc_err [nm/s]",
    "stop_start": "stop_time [s], spike [mN], spike_err [mN]",
    "trace": "t [s], F [mN], V [um/s]",
    "friction_record": "t [s], load_point_displacement [um], mu",
}


def resolve_column(name: str) -> str | None:
    """The canonical column of a written name (calib's names, then the lab names of
    :data:`RECORD_ALIASES`), or ``None``."""
    found = COLUMN_ALIASES.get(name.strip().lower())
    if found is not None:
        return found
    return RECORD_ALIASES.get(normalise_name(name))


def suggest(name: str, candidates, synonyms=None) -> str | None:
    """The known name a mistyped ``name`` most likely means, or ``None``."""
    key = normalise_name(name)
    if synonyms:
        for syn, target in synonyms.items():
            if normalise_name(syn) == key and target in candidates:
                return target
    lowered = {c.lower(): c for c in candidates}
    close = difflib.get_close_matches(key, list(lowered), n=1, cutoff=0.75)
    return lowered[close[0]] if close else None


def guess_kind(columns: list[str]) -> str | None:
    """The kind a set of canonical column names belongs to, or ``None``."""
    names = set(columns)
    if names & {"Vc", "Vc_err", "Vc_lo", "Vc_hi", "direction"}:
        return "vc_table"
    if names & {"stop_time", "spike", "spike_err"}:
        return "stop_start"
    if names & {"mu", "shear_stress", "load_point_displacement", "load_point_velocity"}:
        return "friction_record"
    if names & {"t", "F"}:
        return "trace"
    if "k" in names:  # a table of stiffnesses that lacks its V_c column
        return "vc_table"
    return None

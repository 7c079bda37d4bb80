"""What every part of the report builder shares: the :class:`Builder` (the run being
read, its laws, their colours and parameter views, the problems met so far) and the
cell formatting of the report's tables (numbers by :mod:`calib.presentation`)."""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Callable
from typing import Any

import pandas as pd

from calib import presentation as fmt
from calib.presentation import ParameterView, format_measurement
from calib.reporting import figures
from calib.reporting.blocks import (
    Alert,
    FigureBlock,
)
from calib.reporting.results import SavedRun
from calib.reporting.style import law_colour

__all__ = [
    "MISSING",
    "Builder",
    "file_name",
    "format_number",
    "format_value",
    "format_value_error",
    "now_utc",
    "sampled_label",
    "yes_no",
]

MISSING = "—"

#: sample columns that are bookkeeping, not parameters
NON_PARAMETER_COLUMNS = {"log_likelihood", "log_prior", "log_posterior", "log_prob", "walker"}

KASS_RAFTERY = "R. E. Kass and A. E. Raftery, J. Am. Stat. Assoc. 90, 773 (1995)"

#: the run settings, as a reader calls them (unit in brackets where there is one)
SETTING_WORDS = {
    "models": "friction laws fitted, in this order",
    "walkers": "walkers per ensemble",
    "max_steps": "step cap of every chain [steps]",
    "n_tau": "chain length required to stop [autocorrelation times]",
    "temperatures": "rungs of the thermodynamic-integration ladder",
    "exponent": "ladder spacing: beta_i = (i/(K - 1))^exponent",
    "seed": "seed of every random draw",
    "workers": "local worker processes (— : serial)",
    "scheduler": "dask scheduler (— : none)",
    "resume": "continued from saved chains",
    "posterior": "posteriors and evidence computed",
}

#: diagnostics.extra entries written by the fit, as a reader calls them
EXTRA_WORDS = {
    "stop_start_surrogate_error": (
        "stop-start surrogate against direct simulation at the posterior median"
    ),
    "stop_start_outside_box": "stop-start evaluations outside the surrogate's box",
    "modes": "global mode search before sampling",
    "ensembles": "independent posterior ensembles",
}


# ----------------------------------------------------------------------- formatting


def format_value(value: Any, digits: int = 4) -> str:
    """Any cell value as text: numbers by :func:`calib.presentation.format_number`,
    booleans as yes/no, None as a dash."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return MISSING
    if isinstance(value, int | float):
        return fmt.format_number(value, digits)
    if isinstance(value, str):
        return value
    return json.dumps(value, ensure_ascii=False)


def format_number(value: Any, digits: int = 4) -> str:
    """A table cell (see :func:`format_value`); kept under this name for the paper."""
    return format_value(value, digits)


def format_value_error(value: Any, error: Any = None) -> str:
    """``value ± error`` (see :func:`calib.presentation.format_measurement`)."""
    return MISSING if value is None else format_measurement(value, error)


def yes_no(flag: bool | None) -> str:
    return MISSING if flag is None else ("yes" if flag else "no")


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def file_name(path: str) -> str:
    return str(path).replace("\\", "/").rsplit("/", 1)[-1] if path else "data"


def sampled_label(name: str) -> str:
    """``log10_tau`` -> ``log10(tau)``."""
    return f"log10({name[6:]})" if name.startswith("log10_") else name


# ------------------------------------------------------------------------- builder


class Builder:
    """Collects sections, alerts and problems while reading a :class:`SavedRun`."""

    def __init__(self, run: SavedRun):
        self.run = run
        self.result = run.result
        self.laws = list(run.laws)
        self.colours = {key: law_colour(key, self.laws) for key in self.laws}
        self.alerts: list[Alert] = []
        self.problems: list[str] = list(run.problems)
        self.missing: list[str] = list(run.missing)
        self._laws: dict[str, Any] = {}

    # -- laws and their parameters

    def law(self, key: str):
        """The registered law of a results key, or None (a plugin not loaded)."""
        if key not in self._laws:
            from calib.errors import InputError
            from calib.laws import get_law

            try:
                self._laws[key] = get_law(key)
            except InputError:
                self._laws[key] = None
                self.problems.append(
                    f"law {key!r} is not known to this calib: its parameters are shown in SI "
                    "without the law's display conventions"
                )
        return self._laws[key]

    def law_title(self, key: str) -> str:
        law = self.law(key)
        return f"Law {key}: {law.title}" if law is not None else f"Law {key}"

    def views(self, key: str | None, names, units=None) -> dict[str, ParameterView]:
        """Views of parameters of law ``key`` (None: the first law that declares each),
        noise parameters of the observables included."""
        from calib.observables import NUISANCE_SPECS

        units = dict(units or {})
        out = {}
        for name in names:
            spec = None
            for k in [key] if key is not None else self.laws:
                law = self.law(k)
                found = [s for s in law.specs if s.name == name] if law is not None else []
                if found:
                    spec = found[0]
                    break
            spec = spec or NUISANCE_SPECS.get(name)
            out[name] = (
                fmt.view_of(spec) if spec is not None else ParameterView(name, units.get(name, ""))
            )
        return out

    def figure(
        self,
        name: str,
        title: str,
        caption: str,
        make: Callable[[], Any],
        tight: bool = False,
    ) -> FigureBlock | None:
        """Draw one figure; messages logged while drawing become notes of the report,
        and a figure that cannot be drawn from the saved data is a warning."""
        with figures.captured_messages() as messages:
            try:
                png = figures.to_png(make(), tight=tight)
            except (KeyError, ValueError, TypeError, IndexError) as exc:
                png = None
                self.problems.append(
                    f"figure {name!r} could not be drawn: {type(exc).__name__}: {exc}"
                )
        for message in dict.fromkeys(messages):
            self.problems.append(f"while drawing figure {name!r}: {message}")
        if png is None:
            return None
        return FigureBlock(name=name, title=title, caption=caption, png=png)

    # -- the data files as read

    def vc_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (file_name(record.path), frame)
            for record, frame in self.run.data
            if frame is not None and {"k [N/m]", "Vc [m/s]"} <= set(frame.columns)
        ]

    def stop_start_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (file_name(record.path), frame)
            for record, frame in self.run.data
            if frame is not None and {"stop_time [s]", "spike [N]"} <= set(frame.columns)
        ]

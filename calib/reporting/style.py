"""One look for every report figure: Okabe-Ito colours, sizes readable at report width.

The style is applied with :func:`report_style`, a context manager around
:func:`matplotlib.rc_context`, so importing calib never changes a user's rcParams.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

__all__ = [
    "DIRECTION_COLOURS",
    "DIRECTION_MARKERS",
    "DPI",
    "FIGSIZE",
    "LAW_COLOURS",
    "OKABE_ITO",
    "law_colour",
    "report_style",
]

#: Okabe & Ito (2008) colour-blind-safe palette, in their order
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}

#: colours of the laws, in the order a run fitted them (Okabe-Ito, colour-blind safe)
LAW_COLOURS = tuple(
    OKABE_ITO[name]
    for name in ("blue", "vermillion", "bluish_green", "reddish_purple", "orange", "sky_blue")
)


def law_colour(key: str, laws: Sequence[str] | None = None) -> str:
    """The colour of a law: the i-th of ``laws`` (the laws of a run, in its order) gets
    the i-th of :data:`LAW_COLOURS`; without ``laws``, registered laws in registration
    order and unknown ones after them."""
    if laws is not None and key in laws:
        index = list(laws).index(key)
    else:
        from calib.laws import available_laws

        order = list(available_laws())
        index = order.index(key) if key in order else len(order) + sum(map(ord, key))
    return LAW_COLOURS[index % len(LAW_COLOURS)]


#: measured V_c(up) (found raising the drive velocity) and V_c(down) (lowering it)
DIRECTION_COLOURS = {"up": OKABE_ITO["black"], "down": OKABE_ITO["bluish_green"]}
DIRECTION_MARKERS = {"up": "o", "down": "s"}

#: figure size [in] and resolution [dots per inch] of a report figure
FIGSIZE = (6.4, 4.2)
DPI = 110

_CYCLE = [
    OKABE_ITO[name]
    for name in ("blue", "vermillion", "bluish_green", "orange", "reddish_purple", "sky_blue")
]

RC_PARAMS = {
    "figure.figsize": FIGSIZE,
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "font.size": 10.0,
    "axes.titlesize": 11.0,
    "axes.labelsize": 10.0,
    "legend.fontsize": 9.0,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.6,
    "lines.markersize": 5.0,
    "errorbar.capsize": 2.0,
    "legend.frameon": False,
    "axes.formatter.use_mathtext": True,
    "mathtext.default": "regular",
}


@contextlib.contextmanager
def report_style() -> Iterator[None]:
    """Apply the report style within a ``with`` block and restore rcParams afterwards."""
    import matplotlib as mpl
    from cycler import cycler

    with mpl.rc_context({**RC_PARAMS, "axes.prop_cycle": cycler(color=_CYCLE)}):
        yield

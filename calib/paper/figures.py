"""The reproduction's figures, drawn with matplotlib from computed results only.

One function per figure; :func:`draw_figures` renders them all as PNG bytes in the
report style (:mod:`calib.reporting.style`). Nothing here simulates.
"""

from __future__ import annotations

import numpy as np

from calib.paper.compute import PaperResults
from calib.paper.laws import II, LAWS, MODEL_I, MODEL_II, I  # noqa: F401

__all__ = ["CAPTIONS", "TITLES", "draw_figures"]

UM = 1e6  # m/s -> um/s

#: figure name -> short title
TITLES = {
    "fig3_traces": "Fig. 3",
    "fig4_phase_diagrams": "Fig. 4",
    "fig5_bifurcation_I": "Fig. 5",
    "fig6_bifurcation_II": "Fig. 6",
    "fig7_phase_portrait": "Fig. 7",
    "hysteresis_width": "Hysteresis width",
}

#: figure name -> caption
CAPTIONS = {
    "fig3_traces": "Spring force traces of both models from a frozen film at rest, at two "
    "drive velocities below V_c(up).",
    "fig4_phase_diagrams": "Closed-form Hopf point against the numerical boundaries "
    "(return map, up; Hopf point, down) and the paper's ramp protocol (dV~ = 0.001, dwell 400).",
    "fig5_bifurcation_I": "Model I, maximum spring force of the settled solution going up "
    "and down at the longest dwell (left), and the apparent hysteresis, V_c(up) - V_c(down) on the "
    "ramp grid, against the dwell (right): it shrinks to one grid step as the dwell grows, a "
    "finite-time transient (points at half a step: no width on the grid).",
    "fig6_bifurcation_II": "Model II hysteresis loops with the unstable cycle "
    "(Poincare map) between V_H and V_c(up).",
    "fig7_phase_portrait": "Stable stick-slip cycles (solid) and unstable cycles "
    "(dashed) at a few V between V_H and V_c(up); dots mark the fixed points.",
    "hysteresis_width": "Width of model II's hysteresis loop, V_c(up) - V_H, "
    "from ~10 N/m to 97 % of k_max.",
}


def draw_figures(results: PaperResults, *, dpi: int = 100) -> dict[str, bytes]:
    """Every figure as PNG bytes, keyed by name (the keys of :data:`CAPTIONS`)."""
    from calib.reporting.figures import to_png
    from calib.reporting.style import report_style

    drawers = {
        "fig3_traces": _fig3_traces,
        "fig4_phase_diagrams": _fig4_phase_diagrams,
        "fig5_bifurcation_I": _fig5_bifurcation_I,
        "fig6_bifurcation_II": _fig6_bifurcation_II,
        "fig7_phase_portrait": _fig7_phase_portrait,
        "hysteresis_width": _hysteresis_width,
    }
    with report_style():
        return {name: to_png(draw(results), dpi=dpi) for name, draw in drawers.items()}


def _figure(**kwargs):
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


def _fig3_traces(results: PaperResults):
    from calib.reporting.style import law_colour

    runs = results.traces["runs"]
    n = len(runs[I])
    fig = _figure(figsize=(3.4 * n, 4.6))
    axes = fig.subplots(2, n, squeeze=False)
    for row, m in enumerate(LAWS):
        for col, run in enumerate(runs[m]):
            ax = axes[row, col]
            ax.plot(run["t"], run["F"] * 1e3, color=law_colour(m), lw=1.0)
            ax.set_title(
                f"model {m}: V = {run['V'] * UM:.3g} um/s ({run['fraction']:.0%} of V_c)",
                fontsize=9,
            )
            ax.set_xlabel("t [s]")
            ax.set_ylabel("spring force [mN]")
    fig.suptitle(f"Fig. 3: force traces at k = {results.traces['stiffness'] / 1e3:g} kN/m")
    return fig


def _fig4_phase_diagrams(results: PaperResults):
    from calib.reporting.style import DIRECTION_COLOURS, OKABE_ITO, law_colour

    fig = _figure(figsize=(8.0, 3.6))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, m in zip(axes, LAWS, strict=True):
        ph = results.phase_diagram[m]
        ax.plot(
            ph["closed_form_k"],
            ph["closed_form_V_H"] * UM,
            color="0.4",
            lw=1.2,
            label="V_H, closed form (17)/(25)",
        )
        up = DIRECTION_COLOURS["up"]
        ax.plot(ph["k"], ph["Vc_up"] * UM, "o", mfc="none", color=up, label="V_c(up), return map")
        down = DIRECTION_COLOURS["down"]
        ax.plot(ph["k"], ph["Vc_down"] * UM, "x", ms=4, color=down, label="V_c(down)")
        ax.plot(ph["ramp_k"], ph["ramp_up"] * UM, "^", color=law_colour(m), label="ramp, up")
        ax.plot(
            ph["ramp_k"], ph["ramp_down"] * UM, "v", color=OKABE_ITO["orange"], label="ramp, down"
        )
        ax.set_xscale("log")
        ax.set_xlabel("k [N/m]")
        ax.set_title(f"model {m}")
        ax.text(
            0.05,
            0.08,
            "steady sliding above,\nstick slip below",
            transform=ax.transAxes,
            fontsize=8,
            color="0.3",
        )
    axes[0].set_ylabel("V [um/s]")
    axes[1].legend(fontsize=7, loc="upper right")
    fig.suptitle("Fig. 4: dynamical phase diagrams")
    return fig


def _plot_ramps(ax, steady_V, steady_force, run) -> None:
    """Steady sliding and the up/down ramps' maximum spring force (Figs. 5 and 6)."""
    from calib.reporting.style import DIRECTION_COLOURS

    ax.plot(steady_V, steady_force, color="0.6", lw=1, label="steady sliding")
    ax.plot(
        run["up_V"], run["up_max_force"], "o", ms=3, color=DIRECTION_COLOURS["up"], label="ramp up"
    )
    ax.plot(
        run["down_V"],
        run["down_max_force"],
        "s",
        mfc="none",
        ms=3,
        color=DIRECTION_COLOURS["down"],
        label="ramp down",
    )


def _fig5_bifurcation_I(results: PaperResults):
    """The settled diagram at the longest dwell, and the apparent loop width per dwell."""
    from calib.reporting.style import law_colour

    b1 = results.bifurcation_I
    runs = sorted(b1["runs"], key=lambda r: r["dwell"])
    longest = runs[-1]
    fig = _figure(figsize=(8.4, 3.6))
    ax, ax_w = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    _plot_ramps(ax, b1["steady_V"], b1["steady_force"], longest)
    ax.axvline(b1["nd_V_H"], color="black", lw=0.8, ls=":")
    ax.set_xlabel("V~")
    ax.set_ylabel("max spring force F~")
    ax.set_title(f"dwell {longest['dwell']:g} (dotted: V_H)", fontsize=9)
    ax.legend(fontsize=7)
    dwells = np.array([r["dwell"] for r in runs])
    widths = np.array([r["apparent_width"] for r in runs])
    ax_w.plot(dwells, np.maximum(widths, 0.5 * b1["dv"]), "o-", color=law_colour(I))
    ax_w.axhline(b1["dv"], color="0.5", lw=0.8, ls="--", label="grid step dV~")
    ax_w.set_xscale("log")
    ax_w.set_yscale("log")
    ax_w.set_xlabel("dwell t~")
    ax_w.set_ylabel("V~_c(up) - V~_c(down)")
    ax_w.set_title("apparent hysteresis", fontsize=9)
    ax_w.legend(fontsize=7)
    fig.suptitle(f"Fig. 5: model I at k = {b1['stiffness'] / 1e3:g} kN/m")
    return fig


def _fig6_bifurcation_II(results: PaperResults):
    from calib.reporting.style import law_colour

    b2 = results.bifurcation_II
    fig = _figure(figsize=(4.0 * len(b2), 3.8))
    axes = fig.subplots(1, len(b2), squeeze=False)[0]
    for ax, b in zip(axes, b2, strict=True):
        _plot_ramps(ax, b["steady_V"], b["steady_force"], b)
        if len(b["unstable_V"]):
            ax.plot(
                b["unstable_V"],
                b["unstable_peak_force"],
                "d-",
                ms=4,
                color=law_colour(II),
                label="unstable cycle",
            )
        ax.axvline(b["nd_V_H"], color="black", lw=0.8, ls=":")
        ax.axvline(b["nd_Vc_up"], color="black", lw=0.8, ls="--")
        ax.set_title(
            f"k = {b['stiffness'] / 1e3:g} kN/m: loop {b['loop_width_relative']:.1%} of V_H",
            fontsize=9,
        )
        ax.set_xlabel("V~")
    axes[0].set_ylabel("max spring force F~")
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. 6: model II (dotted: V_H; dashed: V_c(up))")
    return fig


def _fig7_phase_portrait(results: PaperResults):
    from calib.reporting.style import OKABE_ITO

    pr = results.phase_portrait
    fig = _figure(figsize=(6.4, 4.4))
    ax = fig.subplots()
    names = ("blue", "vermillion", "bluish_green", "orange", "reddish_purple")
    colours = [OKABE_ITO[c] for c in names]
    for i, c in enumerate(pr["cycles"]):
        col = colours[i % len(colours)]
        if c["stable"] is not None:
            label = f"V~ = {c['V']:.4g}: stick slip"
            ax.plot(c["stable"].theta, c["stable"].f, color=col, lw=1.0, label=label)
        if c["unstable"] is not None:
            ax.plot(
                c["unstable"].theta,
                c["unstable"].f,
                color=col,
                lw=1.4,
                ls="--",
                label="unstable cycle",
            )
        ax.plot(*c["fixed_point"], "o", color=col, ms=3)
    ax.set_xlabel("theta~")
    ax.set_ylabel("spring force F~")
    ax.set_title(f"Fig. 7: model II at k = {pr['stiffness'] / 1e3:g} kN/m (dots: fixed points)")
    ax.legend(fontsize=7)
    return fig


def _hysteresis_width(results: PaperResults):
    from calib.reporting.style import law_colour

    h = results.hysteresis
    fig = _figure(figsize=(8.0, 3.4))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(h["k"], h["width"] * UM, "o-", ms=3, color=law_colour(II))
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel("k [N/m]")
    ax1.set_ylabel("V_c(up) - V_H [um/s]")
    ax1.set_title("absolute width")
    ax2.plot(h["k"], 100 * h["relative_width"], "o-", ms=3, color=law_colour(II))
    ax2.set_xscale("log")
    ax2.set_xlabel("k [N/m]")
    ax2.set_ylabel("(V_c(up) - V_H)/V_H [%]")
    ax2.set_title("relative width")
    fig.suptitle("Model II hysteresis loop across stiffness")
    return fig

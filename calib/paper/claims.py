"""The paper's numbers beside calib's: one :class:`Claim` per row of the table.

Each row keeps two references apart:

* ``paper`` -- only what Batista & Carlson (Phys. Rev. E 58, 4985 (1998)) print, with
  where they print it (figure caption, section, equation);
* ``expected`` -- a value the paper does not print but that follows from it: a
  closed form of the paper (its equation number) evaluated with the paper's
  parameters, or a measurement by calib, saying which.

calib's value is compared with each reference it has, within that reference's
relative tolerance (a printed value is good to its last digit; a derived one to
the digits it is stated with). A qualitative claim (yes/no) agrees when calib finds
the same answer.
"""

from __future__ import annotations

from dataclasses import dataclass

from calib.paper.compute import PaperResults
from calib.paper.laws import II, LAWS, MODEL_I, MODEL_II, I  # noqa: F401

__all__ = ["Claim", "Reference", "paper_claims"]

UM = 1e6  # m/s -> um/s


@dataclass(frozen=True)
class Reference:
    """A value calib is compared with.

    ``value`` is a number in the claim's unit, or True/False for a qualitative claim;
    ``source`` says where it comes from; ``relative_tolerance`` is how close calib
    must be to agree (None: not compared).
    """

    value: float | bool
    source: str
    relative_tolerance: float | None = None


@dataclass(frozen=True)
class Claim:
    """One row: a quantity, calib's value, and the paper's and the derived references.

    ``calib`` is a number in ``unit`` (or True/False for a qualitative claim, with
    ``calib_detail`` saying what was measured); ``note`` explains a difference.
    """

    quantity: str
    unit: str
    calib: float | bool | None
    paper: Reference | None = None
    expected: Reference | None = None
    note: str = ""
    calib_detail: str = ""

    def agrees_with(self, reference: Reference | None) -> bool | None:
        """Whether calib matches ``reference`` (None: nothing to compare)."""
        if reference is None or self.calib is None:
            return None
        if isinstance(reference.value, bool) or isinstance(self.calib, bool):
            return bool(self.calib) is bool(reference.value)
        if reference.relative_tolerance is None:
            return None
        return bool(
            abs(self.calib - reference.value) <= reference.relative_tolerance * abs(reference.value)
        )

    @property
    def agrees_with_paper(self) -> bool | None:
        return self.agrees_with(self.paper)

    @property
    def agrees_with_expected(self) -> bool | None:
        return self.agrees_with(self.expected)

    def as_dict(self) -> dict:
        """The row as numbers.json holds it."""

        def ref(r: Reference | None, name: str) -> dict:
            return {
                name: None if r is None else r.value,
                f"{name}_source": None if r is None else r.source,
                f"{name}_relative_tolerance": None if r is None else r.relative_tolerance,
            }

        return {
            "quantity": self.quantity,
            "unit": self.unit,
            "calib": self.calib,
            "calib_detail": self.calib_detail,
            **ref(self.paper, "paper"),
            "agrees_with_paper": self.agrees_with_paper,
            **ref(self.expected, "expected"),
            "agrees_with_expected": self.agrees_with_expected,
            "note": self.note,
        }


# where the paper prints what (Batista & Carlson, Phys. Rev. E 58, 4985 (1998))
FIG3 = "Fig. 3 caption: V_c at k = 3.5 kN/m, raising V in small steps"
K_MAX = "Sec. III, after eq. (17): k_max = 7 x 10^4 N/m"
K_MAX_II = "Sec. III, after eq. (25): the same k_max as model I"
PERIODS = "Sec. IV: period of small oscillations at the bifurcation point"
ALPHA_POINT = "Sec. III: alpha set from V_H ~ 10 um/s at k = 440 N/m"
FIG6 = "Fig. 6 caption: the loop width decreases with increasing k"
AFTER_A14 = "Appendix, after eq. (A14): as k -> 0 the hysteresis gap is expected to widen"
#: the paper's parameters (Fig. 3 caption), which its closed forms are evaluated with
WITH_PARAMETERS = (
    "with the paper's parameters (tau = 2 s, sigma = 100 mN, beta = 6e4 N s/m, 1/alpha = 1 um)"
)


def paper_claims(results: PaperResults) -> list[Claim]:
    """Every number and claim of the paper that calib reproduces, in table order."""
    return [
        *_model_I_claims(results),
        *_model_II_claims(results),
        *_common_claims(results),
        *_normal_form_claims(results),
        *_alpha_point_claims(results),
        *_loop_claims(results),
    ]


def _model_I_claims(results: PaperResults) -> list[Claim]:
    ref = results.reference
    fast, ramp = ref.fast[I], ref.ramp[I]
    no_hysteresis = Reference(
        0.475,
        f"eq. (17) {WITH_PARAMETERS}; model I has no hysteresis, V_c(up) = V_H",
        2e-3,
    )
    return [
        Claim(
            "V_H(I) at 3.5 kN/m (eq. 17)",
            "um/s",
            fast.V_H * UM,
            expected=Reference(0.475, f"eq. (17) {WITH_PARAMETERS}", 2e-3),
            note="the paper prints V_c(I) (Fig. 3), not V_H(I); in model I they coincide (Sec. IV)",
        ),
        Claim(
            "V_c(I) up at 3.5 kN/m, fast return map",
            "um/s",
            fast.Vc_up * UM,
            expected=no_hysteresis,
            note=f"tolerance {fast.tolerance * UM:.2g} um/s; equals V_H: no hysteresis. "
            "The paper's 0.475 is from its ramps (next row)",
        ),
        Claim(
            "V_c(I) up at 3.5 kN/m, paper's ramp (dV~ 0.001, dwell 400)",
            "um/s",
            ramp.Vc_up * UM,
            paper=Reference(0.475, FIG3, 3e-3),
            expected=Reference(no_hysteresis.value, no_hysteresis.source, 3e-3),
            note=f"V~ = {ramp.nd_Vc_up:.4g}; down ramp: {ramp.Vc_down * UM:.4g} um/s "
            "(first grid step below V_H)",
        ),
        Claim(
            "V~_H(I) at 3.5 kN/m",
            "",
            fast.nd_V_H,
            expected=Reference(0.285, f"eq. (16) {WITH_PARAMETERS}", 2e-3),
        ),
    ]


def _model_II_claims(results: PaperResults) -> list[Claim]:
    ref = results.reference
    fast, ramp = ref.fast[II], ref.ramp[II]
    return [
        Claim(
            "V_H(II) = V_c(II) down at 3.5 kN/m (eq. 25)",
            "um/s",
            fast.V_H * UM,
            expected=Reference(0.3639, f"eq. (25) {WITH_PARAMETERS}", 1e-3),
        ),
        Claim(
            "V_c(II) up at 3.5 kN/m, paper's ramp",
            "um/s",
            ramp.Vc_up * UM,
            paper=Reference(0.397, FIG3, 2e-3),
            note=f"first V~ on the grid: {ramp.nd_Vc_up:.4g}",
        ),
        Claim(
            "V~_c(II) up on the ramp grid",
            "",
            ramp.nd_Vc_up,
            expected=Reference(
                0.238,
                "the paper's 0.397 um/s (Fig. 3) on its ramp grid dV~ = 0.001 (Sec. IV)",
                1e-6,
            ),
        ),
        Claim(
            "V_c(II) up at 3.5 kN/m, converged (fast return map)",
            "um/s",
            fast.Vc_up * UM,
            expected=Reference(
                0.3955,
                "measured by calib: the ramp's V_c(up) as the dwell -> infinity "
                "(fast return map, V~ ~ 0.2373)",
                1e-3,
            ),
            note=f"V~ = {fast.nd_Vc_up:.5g}; tolerance {fast.tolerance * UM:.2g} um/s",
        ),
    ]


def _common_claims(results: PaperResults) -> list[Claim]:
    ref = results.reference
    k_max_formula = (
        "eq. ({}) at V_H = 0, scalings of eqs. (6), (18) undone: "
        "k_max = theta_M (sigma theta_M^p alpha - beta/tau), p = {}"
    )
    p700 = ref.model_II_at_700
    return [
        Claim(
            "k_max, model I",
            "N/m",
            results.k_max[I],
            paper=Reference(7.0e4, K_MAX, 1e-9),
            expected=Reference(7.0e4, k_max_formula.format(17, 0), 1e-9),
        ),
        Claim(
            "k_max, model II",
            "N/m",
            results.k_max[II],
            paper=Reference(7.0e4, K_MAX_II, 1e-9),
            expected=Reference(7.0e4, k_max_formula.format(25, 1), 1e-9),
        ),
        Claim(
            "period at Hopf, model I (any k)",
            "t~",
            ref.fast[I].nd_hopf_period,
            paper=Reference(9.6, PERIODS + ": 'approximately 9.6'", 5e-3),
            note=f"2 pi sqrt(alpha~ tau~ - 1) = {ref.fast[I].nd_hopf_period:.5g}; "
            f"{ref.fast[I].hopf_period:.4g} s at 3.5 kN/m",
        ),
        Claim(
            "period at Hopf, model II at 700 N/m",
            "t~",
            p700.nd_hopf_period,
            paper=Reference(0.96, PERIODS + ": model II's is 'at least 0.96' (no k given)", 5e-3),
            expected=Reference(0.96, "2 pi sqrt(tau~) (eq. 23 at gamma = 0) at k = 700 N/m", 5e-3),
            note=f"2 pi sqrt(tau~) = {p700.nd_hopf_period:.5g}; {p700.hopf_period:.4g} s",
        ),
    ]


def _normal_form_claims(results: PaperResults) -> list[Claim]:
    ref = results.reference
    return [
        Claim(
            "a1(II) at 3.5 kN/m, corrected (3 alpha~/8)(1 + 1/tau~)",
            "",
            ref.fast[II].a1,
            expected=Reference(
                102.55,
                "normal-form formula (A9) with the rotation's sign corrected "
                "(omega = -Omega for the linear part of (A8))",
                1e-4,
            ),
            note=f"numerical normal form: {ref.a1_numeric:.5g}; > 0: subcritical at every k. "
            "The paper prints eq. (26) instead (next row)",
        ),
        Claim(
            "a1(II) at 3.5 kN/m, printed (alpha~/8)(3/tau~ - 1) (eq. 26)",
            "",
            ref.a1_printed,
            expected=Reference(88.27, "the paper's eq. (26) evaluated at 3.5 kN/m", 1e-4),
            note="the paper prints the formula, not its value; wrong sign of the second "
            "term of (A9): the linear part of (A8) rotates the other way (omega = -Omega)",
        ),
        Claim(
            f"unstable-cycle radius in (w, z) at V~_H + {_sci(ref.normal_form_dv)}, 3.5 kN/m",
            "",
            ref.unstable_radius_wz,
            expected=Reference(
                0.001898,
                "measured by calib (integrating backward in time just above V_H); "
                "sqrt(-gamma/a1) (eqs. A12-A14) with the corrected a1 gives 0.0018977",
                0.01,
            ),
            note=f"sqrt(-gamma/a1): {ref.unstable_radius_normal_form_corrected:.5g} with the "
            f"corrected a1, {ref.unstable_radius_normal_form_printed:.5g} with the printed",
        ),
    ]


def _alpha_point_claims(results: PaperResults) -> list[Claim]:
    ref = results.reference
    return [
        Claim(
            f"V_H({m}) at 440 N/m (paper: 10 um/s used to set alpha)",
            "um/s",
            ref.V_H_at_440[m] * UM,
            paper=Reference(10.0, ALPHA_POINT, 0.05),
            expected=Reference(value, f"eq. ({eq}) {WITH_PARAMETERS}, at k = 440 N/m", 2e-3),
            note=f"inconsistent: with the 1/alpha = 1 um it derives from this point (Sec. "
            f"III) the paper's eq. ({eq}) gives this, not 10 um/s",
        )
        for m, value, eq in ((I, 0.497, 17), (II, 0.406, 25))
    ]


def _loop_claims(results: PaperResults) -> list[Claim]:
    rows = []
    by_k = {round(b["stiffness"]): b for b in results.bifurcation_II}
    k35, k3 = by_k.get(35000), by_k.get(3500)
    if k35 and k3:
        narrower = bool(k35["loop_width"] < k3["loop_width"])
        rows.append(
            Claim(
                "Fig. 6: loop narrower at 35 kN/m than at 3.5 kN/m",
                "",
                narrower,
                paper=Reference(True, FIG6),
                calib_detail=(
                    f"{k35['loop_width'] * UM:.4g} vs {k3['loop_width'] * UM:.4g} um/s "
                    f"({k35['loop_width_relative']:.1%} vs {k3['loop_width_relative']:.1%} of V_H)"
                ),
                note="V_c(up) - V_H by the fast method",
            )
        )
    h = results.hysteresis
    rows.append(
        Claim(
            "hysteresis loop widens as k -> 0 (text after eq. A14)",
            "",
            h["widens_as_k_to_0"],
            paper=Reference(True, AFTER_A14),
            calib_detail=(
                f"relative width peaks at {h['peak_relative_width']:.1%} near "
                f"k = {h['peak_k']:.3g} N/m and falls to "
                f"{h['relative_width_at_smallest_k']:.2%} at {h['smallest_k']:.3g} N/m "
                f"(and to {h['relative_width_at_largest_k']:.2%} at {h['largest_k']:.3g} N/m)"
            ),
            note=f"V_c(up) - V_H, fast method to {h['nd_tolerance']:g} in V~",
        )
    )
    return rows


def _sci(x: float) -> str:
    """2e-05 -> '2e-5'."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e+")

"""Named, parameterised model terms: the catalogue of mechanisms that ``validate`` can find.

Each mechanism changes the baseline Simple Terramechanics model in one physical way, is driven by
one covariate (``covariate``; ``covariates`` lists every covariate it can use, e.g.
``moisture_weakening`` on saturation or, without a dry density, on the moisture content), and
names the quantities it changes. ``calibration`` is not a mechanism either: a global stiffness
and shear-strength multiplier, the recalibration ``validate`` fits before it looks for a cause. ``evaluate_cells`` applies a list of
extension specs (``{"name": ..., "parameters": {...}}``) identically in table mode and in the
raster pipeline, so an extension found by ``validate`` is used by ``run`` unchanged.

Terms act on the soil before the wheel is solved (stiffness multiplier on k, additive change of
the exponent n, multipliers on cohesion and tan(phi)) or on the resistance after it (an added
motion-resistance coefficient). ``empirical`` is not a mechanism: it is a fitted correction of one
output quantity against one covariate, labelled as such.

References
----------
[1] Ding, L., Gao, H., Deng, Z. et al. (2011). Experimental study and analysis on driving wheels'
    performance for planetary exploration rovers moving in deformable soil. J. Terramechanics
    48(1), 27-45 (slip-dependent sinkage exponent N = n0 + n1 s); Lyasko, M. (2010). Slip
    sinkage effect in soil-vehicle mechanics. J. Terramechanics 47(1), 21-31.
[2] Wong, J.Y. (2008). Theory of Ground Vehicles, 4th ed., sec. 2.2 (repetitive loading: the
    soil stiffens under repeated passes, k_u = k0 + Au z_u).
[3] Wong (2008) sec. 2.1-2.3 and the seed (strength varies with moisture; saturation is the
    transition point of soil strength).
[4] McCullough et al. (seed): "all predictions degrade after 20 %" slope.
[5] Bekker, M.G. (1969). Introduction to Terrain-Vehicle Systems (bulldozing resistance grows
    with the square of sinkage).
[6] Wong (2008) sec. 2.4-2.5: pressure-sinkage and shear parameters are measured in situ
    (bevameter) and carry scatter of tens of percent; a recalibration scales the stiffness k of
    the p-z law and the shear strength (c, tan phi) of the Mohr-Coulomb envelope.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np


@dataclass(frozen=True)
class Mechanism:
    name: str
    covariate: str                      # the column (or derived covariate) that drives it
    quantities: tuple[str, ...]         # measured quantities it changes
    parameters: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    initial: tuple[float, ...]
    reference: str
    doc: str
    stage: str = "pre"                  # "pre": soil before the wheel solve; "post": added resistance
    fixed: dict = field(default_factory=dict)
    #: other covariates the term can be driven by: {covariate: (parameters, bounds, initial)};
    #: the parameters of every form together are the term's config parameters
    alternatives: dict = field(default_factory=dict)
    #: the parameters of the term on its own covariate (default: all)
    own_parameters: tuple[str, ...] = ()
    #: the unit of each parameter, in the order of ``parameters``
    units: tuple[str, ...] = ()
    #: values of parameters a model config leaves out (default: the value with no effect, see
    #: :data:`NEUTRAL`); NaN marks an optional parameter that selects a form when given
    defaults: dict = field(default_factory=dict)
    #: alternative covariates that stand in for the term's own only where the data lack it
    #: (moisture content for saturation, in a table without dry density)
    fallback: tuple[str, ...] = ()

    def default(self, parameter: str) -> float:
        """The value of ``parameter`` when a model config does not give it."""
        if parameter in self.defaults:
            return self.defaults[parameter]
        return NEUTRAL.get(parameter, 0.0)

    @property
    def covariates(self) -> tuple[str, ...]:
        """Every covariate the term can use, its own first."""
        return (self.covariate, *self.alternatives)

    def form(self, covariate: str | None = None):
        """(parameters, bounds, initial) of the term driven by ``covariate`` (default: its own)."""
        if covariate is not None and covariate != self.covariate:
            return self.alternatives[covariate]
        idx = [j for j, p in enumerate(self.parameters) if not self.own_parameters or p in self.own_parameters]
        return (tuple(self.parameters[j] for j in idx), tuple(self.bounds[j] for j in idx),
                tuple(self.initial[j] for j in idx))


#: parameter values with no effect (multipliers 1, additive terms 0)
NEUTRAL = {"k_multiplier": 1.0, "shear_multiplier": 1.0}

WHEEL_QUANTITIES = ("sinkage_m", "motion_resistance_coef", "drawbar_pull_N", "dp_coef", "torque_Nm",
                    "max_slope_pct", "go", "speed_kph")
TRACTION_QUANTITIES = ("drawbar_pull_N", "dp_coef", "torque_Nm", "max_slope_pct", "go", "speed_kph")
RESISTANCE_QUANTITIES = ("motion_resistance_coef", "drawbar_pull_N", "dp_coef", "torque_Nm", "max_slope_pct",
                         "go", "speed_kph")


CATALOGUE: dict[str, Mechanism] = {m.name: m for m in (
    Mechanism("slip_sinkage", "slip", WHEEL_QUANTITIES, ("n1_drive", "n1_brake"), ((-0.5, 3.0), (-0.5, 3.0)),
              (0.1, 0.1), "Ding et al. 2011; Lyasko 2010",
              "sinkage exponent grows with slip: n_eff = n + n1_drive max(i,0) + n1_brake max(-i,0)",
              alternatives={"abs_slip": (("n1_drive", "n1_brake"), ((-0.5, 3.0), (-0.5, 3.0)), (0.1, 0.1))},
              units=("1", "1")),
    Mechanism("multi_pass", "pass_number", WHEEL_QUANTITIES, ("a",), ((-0.9, 3.0),), (0.2,),
              "Wong 2008 (repetitive loading)",
              "soil stiffness changes with pass number p: k_eff = k p^a (a > 0 stiffening)", units=("1",)),
    Mechanism("moisture_weakening", "saturation", WHEEL_QUANTITIES, ("loss", "threshold", "threshold_pct"),
              ((0.0, 0.99), (0.3, 0.98), (1.0, 80.0)), (0.5, 0.7, 20.0),
              "Wong 2008; seed (saturation as the strength transition)",
              "above the threshold saturation S_t, k, c and tan(phi) fall linearly to (1 - loss) at S = 1; "
              "with threshold_pct (no dry density, so no saturation) they fall above the moisture content "
              "w_t [%] by loss (w - w_t)/w_t, floored at 1 - loss",
              alternatives={"moisture_pct": (("loss", "threshold_pct"), ((0.0, 0.99), (1.0, 80.0)), (0.5, 20.0))},
              own_parameters=("loss", "threshold"), units=("1", "1", "%"),
              defaults={"threshold": 0.7, "threshold_pct": float("nan")}, fallback=("moisture_pct",)),
    Mechanism("slope_degradation", "slope_pct", TRACTION_QUANTITIES, ("loss",), ((-1.0, 0.99),), (0.3,),
              "McCullough et al. (seed): predictions degrade above ~20 % slope",
              "tan(phi) and c fall by loss * (G - 0.2)/0.8 above 20 % grade G (floor at zero)", units=("1",)),
    Mechanism("bulldozing", "sinkage_ratio", RESISTANCE_QUANTITIES, ("a",), ((0.0, 20.0),), (0.5,),
              "Bekker 1969 (bulldozing resistance ~ z^2)",
              "added motion resistance a (z/R)^2 at the wheel's sinkage ratio z/R", stage="post", units=("1",)),
    Mechanism("calibration", "", WHEEL_QUANTITIES, ("k_multiplier", "shear_multiplier"), ((0.02, 50.0), (0.1, 10.0)),
              (1.0, 1.0), "Wong 2008 sec. 2.4-2.5 (parameter scatter); recalibration, not a mechanism",
              "global recalibration: k x k_multiplier, c and tan(phi) x shear_multiplier", units=("1", "1")),
)}

#: catalogue entries that are not mechanisms (never named as a cause of residual structure)
NOT_MECHANISMS = frozenset({"calibration"})

#: internal covariates of a per-row calibration field (``validate`` only; log multipliers)
FIELD_K, FIELD_SHEAR = "_log_k_field", "_log_shear_field"


def mechanism(name: str) -> Mechanism:
    try:
        return CATALOGUE[name]
    except KeyError:
        raise KeyError(f"unknown extension '{name}' (known: {', '.join(CATALOGUE)}, empirical)") from None


class MissingCovariate(KeyError):
    """An extension term needs a covariate that the caller does not provide."""

    def __init__(self, term: str, covariate: str):
        super().__init__(f"extension '{term}' needs the covariate '{covariate}', which is not available here")
        self.term, self.covariate = term, covariate


def _covariate(name, covariates, required_by):
    if name not in covariates or covariates[name] is None:
        raise MissingCovariate(required_by, name)
    return np.asarray(covariates[name], dtype=float)


def empirical_corrections(extensions, covariates: dict) -> list:
    """Additive corrections per output quantity from 'empirical' extensions (labelled empirical).

    An empirical spec: ``{"name": "empirical", "quantity": q, "covariate": x, "knots": [...],
    "coefficients": [...], "x_mean": m, "x_scale": s, "relative_eps": e or None}``: a
    piecewise-linear (hinge) function of the standardised covariate fitted to the residuals
    (relative residuals (m - p)/(|p| + e) when ``relative_eps`` is given); it extrapolates
    linearly. Returns [(quantity, correction, relative_eps)], in order, for ``apply_empirical``
    (several corrections of one quantity apply one after the other).
    """
    out = []
    for ext in extensions or ():
        if ext["name"] != "empirical":
            continue
        x = _covariate(ext["covariate"], covariates, "empirical")
        out.append((ext["quantity"], hinge_eval(x, ext["x_mean"], ext["x_scale"], ext["knots"], ext["coefficients"]),
                    ext.get("relative_eps")))
    return out


def apply_empirical(value, correction, relative_eps=None):
    """Corrected value: additive, or relative to (|value| + eps) when ``relative_eps`` is set."""
    if relative_eps is None:
        return value + correction
    return value + correction * (np.abs(value) + relative_eps)


def hinge_design(x, x_mean, x_scale, knots):
    """Columns [1, xs, max(0, xs - k1), ...] of a piecewise-linear basis, xs = (x - mean)/scale."""
    xs = (np.asarray(x, dtype=float) - x_mean) / x_scale
    cols = [np.ones_like(xs), xs] + [np.maximum(xs - k, 0.0) for k in np.asarray(knots, dtype=float)]
    return np.stack(cols, axis=-1)


def hinge_eval(x, x_mean, x_scale, knots, coefficients):
    return hinge_design(x, x_mean, x_scale, knots) @ np.asarray(coefficients, dtype=float)


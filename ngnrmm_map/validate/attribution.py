"""Calibrate, then covariate, then mechanism: the fitting and the paired tests behind a finding.

Every term is fitted through the model, so it moves every measured quantity consistently, and
every term carries the same recalibration nuisance: a stiffness and a shear-strength multiplier,
per soil where the data allow it (:func:`soil_ids`). A term therefore gets credit only for
structure along its covariate, within soils; a soil-wide misfit is calibration.

* ``calibration``: the nuisance alone (log k and log shear multipliers, one level per soil).
* flexible term of a covariate x: the nuisance plus a piecewise-linear function of x (hinge
  basis, knots at the quartiles) in both log multipliers, the covariate's "unconstrained" term.
  It is not forced monotone, so V-shaped dependence (slip from braking to driving) fits too.
* mechanism: the catalogue term's own parameters plus the nuisance.

Fitting is Levenberg-Marquardt on the normalised residuals of all continuous measured
quantities. The multipliers act per row and rows are independent, so their Jacobian comes from
two perturbed evaluations whatever the number of basis functions; mechanism parameters are
differenced one by one.

Terms are compared by the held-out error per group (the grouped K-fold's held-out unit) with a
paired sign-flip randomisation test (Fisher's randomisation test for paired differences, e.g.
Good, P. (2005). Permutation, Parametric and Bootstrap Tests of Hypotheses, 3rd ed., ch. 3) on
the sum of the per-group differences d of held-out loss (so the test orders terms as their
held-out gains do); exact over all 2^G sign patterns for G <= 12 groups. Several terms against
one reference use the maximum of the sums over the terms (Westfall & Young 1993), which
controls the family-wise error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..physics.extensions import FIELD_K, FIELD_SHEAR, Mechanism, hinge_design
from ..table import SOIL_PARAM_COLUMNS, PreparedRows, evaluate_prepared
from .diagnose import _knots
from .paired import paired_max_p, paired_p  # noqa: F401
from .scoring import diagnostic_scale

#: log-multiplier range of the per-row field (a factor of e^4 ~ 55 either way)
FIELD_LIMIT = 4.0
FD_STEP = 1e-3
#: ridge on the per-soil deviations and on the hinge coefficients, relative to the mean
#: curvature of the fit (numerical stabilisation, not a prior)
RIDGE_SOIL = 1e-2
RIDGE_HINGE = 1e-3
#: rows a soil needs (and the fewest soils) for a per-soil calibration
MIN_SOIL_ROWS = 12
FIELD_TERM = {"name": "calibration", "parameters": {}, "row_field": True}


def soil_ids(df) -> np.ndarray | None:
    """One label per row for its soil: the USCS class, or the explicit soil-parameter set.

    None when there is one soil only, or when a soil has fewer than ``MIN_SOIL_ROWS`` rows (the
    calibration is then global).
    """
    n = len(df)
    lab = np.array([""] * n, dtype=object)
    if "uscs" in df.columns:
        lab = lab + df["uscs"].astype(str).str.strip().str.upper().to_numpy(dtype=object)
    cols = [c for c in SOIL_PARAM_COLUMNS if c in df.columns]
    if cols:
        vals = df[cols].astype(float).round(9).astype(str).agg("|".join, axis=1).to_numpy(dtype=object)
        lab = lab + "|" + vals
    uniq, counts = np.unique(lab.astype(str), return_counts=True)
    if len(uniq) < 2 or counts.min() < MIN_SOIL_ROWS:
        return None
    return lab.astype(str)


@dataclass
class Basis:
    """Columns of the log-multiplier field: a global level, per-soil deviations, hinge(x)."""

    soils: list            # soil labels with a deviation column
    x_mean: float = 0.0
    x_scale: float = 1.0
    x_lo: float = 0.0
    x_hi: float = 0.0
    knots: tuple = ()
    has_x: bool = False

    @property
    def size(self):
        return 1 + len(self.soils) + ((1 + len(self.knots)) if self.has_x else 0)

    def ridge(self):
        w = [0.0] + [RIDGE_SOIL] * len(self.soils) + ([RIDGE_HINGE] * (1 + len(self.knots)) if self.has_x else [])
        return np.array(w)

    def matrix(self, soil, x):
        n = len(x) if x is not None else len(soil) if soil is not None else 0
        cols = [np.ones(n)]
        for s in self.soils:
            cols.append((soil == s).astype(float))
        if self.has_x:
            xx = np.clip(np.asarray(x, float), self.x_lo, self.x_hi)
            H = hinge_design(np.nan_to_num(xx, nan=self.x_mean), self.x_mean, self.x_scale, self.knots)[:, 1:]
            H[~np.isfinite(xx)] = 0.0
            cols.extend(H.T)
        return np.stack(cols, axis=1)


def make_basis(soil, x, rows) -> Basis:
    soils = sorted(set(soil[rows])) if soil is not None else []
    if x is None:
        return Basis(soils)
    xt = x[rows & np.isfinite(x)]
    m, s = float(np.mean(xt)), float(np.std(xt)) or 1.0
    return Basis(soils, m, s, float(np.min(xt)), float(np.max(xt)), tuple(float(k) for k in _knots((xt - m) / s)), True)


@dataclass
class Term:
    """A model term to fit: an optional catalogue mechanism (in one of its covariate forms) and
    optionally a flexible function of one covariate, always with the calibration nuisance."""

    label: str
    mech: Mechanism | None = None
    form_covariate: str | None = None
    flex_covariate: str | None = None
    nuisance: bool = True
    per_soil: bool = True          # per-soil levels of the nuisance (where the data allow)

    def form(self):
        if self.mech is None:
            return (), (), ()
        return self.mech.form(self.form_covariate)

    def starts(self):
        names, _, init = self.form()
        if self.mech is None:
            return [()]
        if self.mech.name == "moisture_weakening":
            if "threshold_pct" in names:
                return [(0.5, t) for t in (8.0, 14.0, 20.0, 28.0)]
            return [(0.5, t) for t in (0.5, 0.65, 0.8, 0.9)]
        if self.mech.name == "slip_sinkage":
            return [(0.1, 0.1), (0.8, 0.8)]
        return [init]


@dataclass
class Fit:
    term: Term
    params: dict
    basis: Basis | None
    gamma_k: np.ndarray | None
    gamma_s: np.ndarray | None

    def extension(self):
        return [{"name": self.term.mech.name, "parameters": dict(self.params)}] if self.term.mech else []

    def multipliers(self, soil=None):
        """Global (and per-soil) k and shear multipliers of the nuisance."""
        if self.gamma_k is None:
            return None
        out = {"k_multiplier": float(np.exp(self.gamma_k[0])), "shear_multiplier": float(np.exp(self.gamma_s[0]))}
        if self.basis.soils:
            out["per_soil"] = {s: {"k_multiplier": float(np.exp(self.gamma_k[0] + self.gamma_k[1 + j])),
                                   "shear_multiplier": float(np.exp(self.gamma_s[0] + self.gamma_s[1 + j]))}
                               for j, s in enumerate(self.basis.soils)}
        return out


def residual_weights(setup) -> dict:
    """Per-row weights of the residuals, so that measurement noise is roughly homoscedastic and
    every quantity weighs the same at the baseline.

    The noise scale of a row is the one ``scoring.diagnostic_residual`` uses: relative to the
    baseline prediction (|p| + 10 % of the median |p|) for sinkage, resistance, torque and
    speed, per unit normal load for drawbar pull, absolute otherwise (a weighted least-squares
    problem with the weights fixed at the baseline, so the objective does not move with the
    fit). Each quantity is then divided by the RMS of its weighted baseline residual.
    """
    base, _ = setup.predict(np.ones(len(setup.df), bool), [])
    out = {}
    for q in setup.quantities:
        den = diagnostic_scale(q, base)
        w = 1.0 / np.where(np.isfinite(den) & (den > 0), den, np.nan)
        r = (base[q] - setup.measured[q]) * w
        rms = float(np.sqrt(np.nanmean(r * r))) if np.isfinite(r).any() else 1.0
        sd = float(np.nanstd(setup.measured[q] * w))
        out[q] = np.nan_to_num(w, nan=0.0) / max(rms, 1e-3 * sd, 1e-12)
    return out


def predict_fields(setup, rows, extensions, log_k=None, log_s=None) -> dict:
    """Predictions of ``setup``'s ``rows`` with ``extensions`` and, if given, per-row log stiffness
    and log strength multiplier fields (the calibration and flexible terms)."""
    if log_k is None:
        res, _ = setup.predict(rows, extensions)
        return res
    prep = setup.prepared(rows)
    groups = []
    for m, gear, soil, grade, slip, c in prep.groups:
        c = {**c, FIELD_K: np.clip(log_k, -FIELD_LIMIT, FIELD_LIMIT)[m],
             FIELD_SHEAR: np.clip(log_s, -FIELD_LIMIT, FIELD_LIMIT)[m]}
        groups.append((m, gear, soil, grade, slip, c))
    res, _ = evaluate_prepared(PreparedRows(prep.n, groups),
                               list(setup.options.extensions) + list(extensions) + [FIELD_TERM])
    return res


class Fitter:
    """Fits and predicts terms on row subsets of a ``scoring.Setup``."""

    def __init__(self, setup, covariates: dict):
        self.setup = setup
        self.cov = covariates
        self.soil = soil_ids(setup.df)
        self.qs = [q for q in setup.quantities if q != "go"]
        self.weights = residual_weights(setup)
        self._cal_cache: dict[tuple[bytes, bool], Fit] = {}

    # ---------------------------------------------------------------- evaluation
    def predict(self, rows, extensions, log_k=None, log_s=None):
        return predict_fields(self.setup, rows, extensions, log_k, log_s)

    def _resid(self, rows, res):
        parts = []
        for q in self.qs:
            r = (res[q] - self.setup.measured[q][rows]) * self.weights[q][rows]
            parts.append(np.where(np.isfinite(r), r, 0.0))
        return np.concatenate(parts)

    # ---------------------------------------------------------------- fitting
    def fit(self, term: Term, rows) -> Fit:
        names, bounds, _ = term.form()
        lo = np.array([b[0] for b in bounds], float)
        hi = np.array([b[1] for b in bounds], float)
        basis: Any = None      # a Basis wherever nb > 0 (the branches below test nb, not basis)
        if term.nuisance or term.flex_covariate:
            x = self.cov[term.flex_covariate] if term.flex_covariate else None
            soil = self.soil if term.per_soil else None
            basis = make_basis(soil, x, rows)
            B = basis.matrix(soil[rows] if soil is not None else None, x[rows] if x is not None else
                             np.zeros(int(rows.sum())))
        nb = basis.size if basis is not None else 0
        npar = len(names)
        nr = int(rows.sum())

        def unpack(theta):
            phi = theta[:npar]
            ext = [{"name": term.mech.name, "parameters": dict(zip(names, map(float, phi)))}] if term.mech else []
            if nb:
                return ext, B @ theta[npar:npar + nb], B @ theta[npar + nb:]
            return ext, None, None

        def resid(theta):
            ext, lk, ls = unpack(theta)
            return self._resid(rows, self.predict(rows, ext, lk, ls))

        def jac(theta, r0):
            cols = []
            ext, lk, ls = unpack(theta)
            for j in range(npar):
                h = FD_STEP * max(hi[j] - lo[j], 1e-3)
                t = theta.copy()
                t[j] = t[j] + h if t[j] + h <= hi[j] else t[j] - h
                cols.append((resid(t) - r0) / (t[j] - theta[j]))
            if nb:
                dk = (self._resid(rows, self.predict(rows, ext, lk + FD_STEP, ls)) - r0) / FD_STEP
                ds = (self._resid(rows, self.predict(rows, ext, lk, ls + FD_STEP)) - r0) / FD_STEP
                nq = len(self.qs)
                for d in (dk, ds):
                    J = (d.reshape(nq, nr)[:, :, None] * B[None]).reshape(nq * nr, nb)
                    cols.extend(J.T)
            return np.stack(cols, axis=1)

        lo_all = np.concatenate([lo, np.full(2 * nb, -np.inf)])
        hi_all = np.concatenate([hi, np.full(2 * nb, np.inf)])
        ridge_shape = np.concatenate([np.zeros(npar), basis.ridge(), basis.ridge()]) if nb else np.zeros(npar)
        best = None
        g0 = np.zeros(2 * nb)
        field_starts = [g0]
        if nb and (npar or basis.has_x):
            # continuation: start from the nuisance alone fitted on the same rows, so that the
            # richer term starts where calibration ends (the robust objective is not convex)
            cal = self.calibration(rows, term.per_soil)
            assert cal.basis is not None and cal.gamma_k is not None and cal.gamma_s is not None
            nc = cal.basis.size
            g0[:nc], g0[nb:nb + nc] = cal.gamma_k, cal.gamma_s
        elif nb and basis.soils:
            # per-soil calibration: continue from the global one
            glob = self.calibration(rows, False)
            assert glob.gamma_k is not None and glob.gamma_s is not None
            g0[0], g0[nb] = glob.gamma_k[0], glob.gamma_s[0]
        elif nb:
            # global calibration: the neutral stiffness and a factor 2.5 either way
            field_starts = [np.array([lk, ls]) for lk, ls in ((0.0, 0.0), (-0.9, 0.0), (0.9, 0.0))]
        for g in field_starts:
            for x0 in term.starts():
                theta0 = np.concatenate([np.clip(np.array(x0, float), lo + 1e-9, hi - 1e-9), g])
                theta, cost = _levenberg_marquardt(resid, jac, theta0, lo_all, hi_all, ridge_shape)
                if best is None or cost < best[1]:
                    best = (theta, cost)
        assert best is not None
        theta = best[0]
        params = dict(zip(names, map(float, theta[:npar])))
        gk = theta[npar:npar + nb] if nb else None
        gs = theta[npar + nb:] if nb else None
        return Fit(term, params, basis, gk, gs)

    def calibration(self, rows, per_soil=True) -> Fit:
        """The calibration nuisance alone fitted on ``rows`` (cached)."""
        key = (np.asarray(rows, bool).tobytes(), per_soil)
        cal = self._cal_cache.get(key)
        if cal is None:
            cal = self._cal_cache[key] = self.fit(Term("calibration", per_soil=per_soil), rows)
        return cal

    def predict_fit(self, fit: Fit, rows):
        ext = fit.extension()
        if fit.basis is None:
            return self.predict(rows, ext)
        x = self.cov[fit.term.flex_covariate][rows] if fit.term.flex_covariate else np.zeros(int(rows.sum()))
        soil = self.soil[rows] if self.soil is not None and fit.basis.soils else None
        B = fit.basis.matrix(soil, x)
        return self.predict(rows, ext, B @ fit.gamma_k, B @ fit.gamma_s)

    def _stacked(self, res, rows, scale):
        """Predictions on the noise scale ``scale`` (quantity -> per-row divisor), quantities x rows."""
        return np.stack([np.asarray(res[q], float) / scale[q] for q in self.qs])

    def directions(self, fit: Fit, rows):
        """The calibrated state of ``fit`` on ``rows`` and the model's response there: residuals
        (quantities x rows) and the responses to the log stiffness and log strength fields
        (quantities x rows x 2), and the state for ``mechanism_directions``.

        The scale is the diagnosis's (relative for sinkage, resistance, torque and speed, per unit
        load for drawbar pull), taken at the calibrated predictions rather than the baseline's, so
        that the residuals are homoscedastic where the calibrated model is right, whatever the
        baseline's misfit; each quantity is then scaled to unit RMS."""
        assert fit.basis is not None and fit.gamma_k is not None and fit.gamma_s is not None
        x = self.cov[fit.term.flex_covariate][rows] if fit.term.flex_covariate else np.zeros(int(rows.sum()))
        soil = self.soil[rows] if self.soil is not None and fit.basis.soils else None
        B = fit.basis.matrix(soil, x)
        lk, ls = B @ fit.gamma_k, B @ fit.gamma_s
        ext = fit.extension()
        raw = self.predict(rows, ext, lk, ls)
        scale = {}
        for q in self.qs:
            d = diagnostic_scale(q, raw)
            d = np.where(np.isfinite(d) & (d > 0), d, np.nan)
            r = (self.setup.measured[q][rows] - raw[q]) / d
            rms = float(np.sqrt(np.nanmean(r * r))) if np.isfinite(r).any() else 1.0
            scale[q] = d * max(rms, 1e-12)
        p0 = self._stacked(raw, rows, scale)
        jk = (self._stacked(self.predict(rows, ext, lk + FD_STEP, ls), rows, scale) - p0) / FD_STEP
        js = (self._stacked(self.predict(rows, ext, lk, ls + FD_STEP), rows, scale) - p0) / FD_STEP
        meas = np.stack([self.setup.measured[q][rows] / scale[q] for q in self.qs])
        state = {"lk": lk, "ls": ls, "p0": p0, "scale": scale}
        return p0 - meas, np.stack([jk, js], axis=-1), state

    def mechanism_directions(self, term: Term, rows, state):
        """Response of the normalised predictions to each parameter of ``term``'s mechanism, at its
        initial values, on the calibrated state (quantities x rows x parameters)."""
        assert term.mech is not None
        names, bounds, init = term.form()
        base = [{"name": term.mech.name, "parameters": dict(zip(names, map(float, init)))}]
        p0 = self._stacked(self.predict(rows, base, state["lk"], state["ls"]), rows, state["scale"])
        cols = []
        for j, nm in enumerate(names):
            h = FD_STEP * max(bounds[j][1] - bounds[j][0], 1e-3)
            par = dict(zip(names, map(float, init)))
            par[nm] = par[nm] + h if par[nm] + h <= bounds[j][1] else par[nm] - h
            ext = [{"name": term.mech.name, "parameters": par}]
            cols.append((self._stacked(self.predict(rows, ext, state["lk"], state["ls"]), rows, state["scale"]) - p0)
                        / (par[nm] - init[j]))
        return np.stack(cols, axis=-1)

    def heldout(self, term: Term, folds, k):
        """Held-out predictions of every measured quantity, each fold from a fit on the others."""
        n = len(self.setup.df)
        out = {q: np.full(n, np.nan) for q in self.setup.quantities}
        for f in range(k):
            tr, te = folds != f, folds == f
            if te.sum() == 0 or tr.sum() < 4:
                continue
            plain = term.mech is None and term.flex_covariate is None and term.nuisance
            fit = self.calibration(tr, term.per_soil) if plain else self.fit(term, tr)
            res = self.predict_fit(fit, te)
            for q in self.setup.quantities:
                out[q][te] = res[q]
        return out

    def group_sse(self, held, units):
        """Held-out robust loss of the normalised residuals per held-out unit (group), summed over
        the continuous measured quantities (:func:`robust_loss`)."""
        e = np.zeros(len(self.setup.df))
        for q in self.qs:
            r = (held[q] - self.setup.measured[q]) * self.weights[q]
            e += np.where(np.isfinite(r), robust_loss(np.nan_to_num(r)), 0.0)
        uniq, inv = np.unique(units, return_inverse=True)
        return np.bincount(inv, weights=e, minlength=len(uniq))


def robust_loss(r):
    """Soft-L1 loss 2 (sqrt(1 + r^2) - 1) of normalised residuals (quadratic for |r| << 1, linear
    beyond): rows the reduced-order model puts in another regime (a wheel near buried) cannot
    dominate a fit or a comparison (Huber 1981; scipy's ``soft_l1``)."""
    return 2.0 * (np.sqrt(1.0 + r * r) - 1.0)


def _levenberg_marquardt(resid, jac, theta, lo, hi, ridge_shape, max_iter=25, tol=1e-5):
    """Bounded (projected) Levenberg-Marquardt on sum(robust_loss(r)) + 0.5 sum(w theta^2),
    by iteratively reweighted least squares (weights 1/sqrt(1 + r^2)).

    The ridge weights are ``ridge_shape`` times the mean curvature diag(J^T J) of the first
    iteration (Marquardt 1963, with Tikhonov stabilisation of the basis coefficients).
    """
    r = resid(theta)
    w = None
    lam = 1e-3
    for _ in range(max_iter):
        J = jac(theta, r)
        irls = 1.0 / np.sqrt(1.0 + r * r)
        A = J.T @ (J * irls[:, None])
        if w is None:
            w = ridge_shape * max(float(np.mean(np.diag(A))), 1e-12)
            cost = float(np.sum(robust_loss(r)) + 0.5 * np.sum(w * theta ** 2))
        g = J.T @ (irls * r) + w * theta
        A = A + np.diag(w)
        d = np.diag(A).copy() + 1e-12
        improved = False
        for _ in range(8):
            try:
                step = np.linalg.solve(A + lam * np.diag(d), -g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            new = np.clip(theta + step, lo, hi)
            rn = resid(new)
            cn = float(np.sum(robust_loss(rn)) + 0.5 * np.sum(w * new ** 2))
            if np.isfinite(cn) and cn < cost:
                rel = (cost - cn) / max(cost, 1e-300)
                theta, r, cost = new, rn, cn
                lam = max(lam / 5, 1e-9)
                improved = True
                break
            lam *= 6
        if not improved or rel < tol:
            break
    return theta, cost

"""Where the error lives: held-out explained fraction of residuals per covariate, with a
permutation test that controls the family-wise error over covariates (max statistic).

A covariate's explained fraction is 1 - SSE/SSE_null of a piecewise-linear (hinge) regression of
the residual on the covariate, fitted on training folds and scored on the held-out fold; the null
predicts the training mean. The p-value compares it with the largest explained fraction over all
covariates when the residuals are permuted (Westfall & Young 1993 max-T style), so many
covariates do not make chance structure look significant.
"""

from __future__ import annotations

import numpy as np

from ..physics.extensions import hinge_design

RIDGE = 1e-6


def make_folds(n, k, groups=None, seed=0):
    """Fold index per row: grouped K-fold when ``groups`` is given (whole groups held out)."""
    rng = np.random.default_rng(seed)
    if groups is not None:
        uniq = np.array(sorted(set(groups), key=str), dtype=object)
        k = min(k, len(uniq))
        perm = rng.permutation(len(uniq))
        fold_of_group = {uniq[j]: i % k for i, j in enumerate(perm)}
        return np.array([fold_of_group[g] for g in groups]), k
    k = min(k, n)
    f = np.arange(n) % k
    return rng.permutation(f), k


def _knots(xs, most=3):
    """Knots of the hinge basis of the (standardised) covariate values ``xs``: the quartiles, or
    the interior values of a covariate of at most 5 distinct values; ``most`` = 1: the one
    knot nearest the median."""
    u = np.unique(xs)
    if len(u) <= 2:
        return np.array([])
    if len(u) <= 5 and len(u) - 2 <= most:
        return u[1:-1]
    if most == 1:
        mid = u[(u > u[0]) & (u < u[-1])]
        return np.array([mid[np.argmin(np.abs(mid - np.median(xs)))]])
    return np.quantile(xs, [0.25, 0.5, 0.75])



def fit_hinge(x, r):
    """Fit r ~ hinge(x) by ridge-regularised least squares; returns the spec used by extensions."""
    m, s = float(np.mean(x)), float(np.std(x)) or 1.0
    knots = _knots((x - m) / s)
    X = hinge_design(x, m, s, knots)
    beta = np.linalg.solve(X.T @ X + RIDGE * np.eye(X.shape[1]), X.T @ r)
    return {"x_mean": m, "x_scale": s, "knots": [float(k) for k in knots], "coefficients": [float(b) for b in beta]}


class CovariateScorer:
    """Precomputed held-out projections for one covariate, so that permutations are cheap."""

    def __init__(self, x, folds, k):
        self.ok = np.isfinite(x)
        self.parts = []
        for f in range(k):
            tr = self.ok & (folds != f)
            te = self.ok & (folds == f)
            if tr.sum() < 4 or te.sum() == 0:
                continue
            xt = x[tr]
            m, s = xt.mean(), xt.std() or 1.0
            knots = _knots((xt - m) / s)
            Xtr = hinge_design(xt, m, s, knots)
            Xte = hinge_design(x[te], m, s, knots)
            # the fold's ridge solve, kept as the design and the inverse normal matrix (rows x
            # basis): a rows x rows hat matrix would grow with the square of the table
            A_inv = np.linalg.inv(Xtr.T @ Xtr + RIDGE * np.eye(Xtr.shape[1]))
            self.parts.append((np.flatnonzero(tr), np.flatnonzero(te), Xtr, Xte, A_inv))

    def explained(self, r):
        sse = sse0 = 0.0
        for tr, te, Xtr, Xte, A_inv in self.parts:
            rt = r[tr]
            pred = Xte @ (A_inv @ (Xtr.T @ rt))
            sse += float(np.sum((r[te] - pred) ** 2))
            sse0 += float(np.sum((r[te] - rt.mean()) ** 2))
        return 1.0 - sse / sse0 if sse0 > 0 else 0.0


def covariate_structure(residual, covariates: dict, folds, k, n_perm=199, seed=0):
    """Explained fraction and max-statistic permutation p-value of every covariate.

    Returns a list of dicts sorted by explained fraction: name, explained_fraction, p_value.
    """
    r = np.asarray(residual, dtype=float)
    rows = np.isfinite(r)
    names, scorers = [], []
    for name, x in covariates.items():
        x = np.asarray(x, dtype=float)
        ok = rows & np.isfinite(x)
        if ok.sum() < 8 or np.nanstd(x[ok]) == 0:
            continue
        xx = np.where(ok, x, np.nan)
        sc = CovariateScorer(xx, folds, k)
        if sc.parts:
            names.append(name)
            scorers.append(sc)
    if not names:
        return []
    r0 = np.where(rows, r, 0.0)
    obs = np.array([sc.explained(np.where(sc.ok & rows, r0, 0.0)) for sc in scorers])
    rng = np.random.default_rng(seed)
    idx = np.flatnonzero(rows)
    maxnull = np.empty(n_perm)
    for b in range(n_perm):
        rp = r0.copy()
        rp[idx] = r0[rng.permutation(idx)]
        maxnull[b] = max(sc.explained(rp) for sc in scorers)
    out = []
    for name, e in zip(names, obs):
        p = (1 + int(np.sum(maxnull >= e))) / (n_perm + 1)
        out.append({"name": name, "explained_fraction": float(e), "p_value": float(p)})
    return sorted(out, key=lambda d: -d["explained_fraction"])

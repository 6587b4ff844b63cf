"""Within-group evidence: does a covariate that varies inside the groups (a slip sweep, a pass
series, a moisture series on one soil) explain the residuals inside them?

The group sign-flip test (``paired``) asks whether a term fitted on other groups predicts a held-out
group better; with G groups it has 2^G sign patterns, so with 5 groups no p-value can fall below
1/32, and a family-wise p over several covariates hardly below 0.2, however clear the trend inside
every group. This test uses the variation inside the groups instead.

Statistic (per covariate x and measured quantity q): the residual r of the calibrated model (on the
normalised scale the fits use) and a piecewise-linear basis of x (hinge, knots at the quartiles),
both centred within groups; T_q = r' X (X'X)^-1 X' r / r'r, the share of the within-group residual
variance that x explains. T = sum over the quantities.

Null: within every group, the residuals do not depend on x, so x is exchangeable within groups
(restricted permutations, Anderson & ter Braak 2003, "Permutation tests for multi-factorial analysis
of variance", J. Stat. Comput. Simul. 73: 85-113). x is permuted within groups, the same
permutation applied to every covariate, and the family-wise p of each covariate compares its T
with the null of the largest T over the covariates (Westfall & Young 1993 max-T), as the sign-flip
scan does.

The test applies to the covariates whose within-group share of variance is at least
``MIN_WITHIN_SHARE``; a covariate constant within groups (a load per group) has no within-group
evidence and is judged by the sign-flip test alone. ``within_gain`` is the chance-corrected T:
(T - mean null T) / (n_quantities - mean null T).
"""

from __future__ import annotations

import numpy as np

from ..physics.extensions import hinge_design
from .diagnose import _knots

#: within-group share of a covariate's variance below which it has no within-group evidence
MIN_WITHIN_SHARE = 0.05
RIDGE = 1e-9
#: cells of the permuted design held at once (memory bound of the batched solve)
BLOCK_CELLS = 4_000_000


def within_share(x, groups) -> float:
    """Share of the variance of x (finite rows) that lies within groups."""
    ok = np.isfinite(x)
    if ok.sum() < 2:
        return 0.0
    _, inv = np.unique(groups[ok], return_inverse=True)
    v = x[ok]
    mean = np.bincount(inv, weights=v) / np.bincount(inv)
    tot = float(np.sum((v - v.mean()) ** 2))
    return float(np.sum((v - mean[inv]) ** 2) / tot) if tot > 0 else 0.0


def _centre(a, inv, ng):
    """Columns of ``a`` (rows x k, or rows x perms x k) minus their group means."""
    cnt = np.bincount(inv, minlength=ng).astype(float)
    flat = a.reshape(a.shape[0], -1)
    sums = np.zeros((ng, flat.shape[1]))
    np.add.at(sums, inv, flat)
    return a - (sums / np.maximum(cnt, 1)[:, None])[inv].reshape(a.shape)


def _within_perm(inv, seed, b):
    """Permutation ``b`` of the rows, within the groups ``inv``: position i takes the row
    ``perm[i]``, of the same group. Keyed by (seed, b), so that every covariate's subset of usable
    rows is permuted by the same random keys."""
    key = np.random.default_rng([seed, b]).random(len(inv))
    perm = np.empty(len(inv), dtype=np.int64)
    perm[np.argsort(inv, kind="stable")] = np.lexsort((key, inv))
    return perm


def _stat(r, inv, ng, H):
    """T of residual ``r`` (rows) against designs ``H`` (perms x rows x k), per permutation."""
    rc = _centre(r[:, None], inv, ng)[:, 0]
    den = float(rc @ rc)
    if den <= 0:
        return np.zeros(H.shape[0])
    Xc = _centre(np.transpose(H, (1, 0, 2)), inv, ng).transpose(1, 0, 2)     # perms x rows x k
    A = np.einsum("bik,bil->bkl", Xc, Xc) + RIDGE * np.eye(H.shape[2])[None]
    v = np.einsum("bik,i->bk", Xc, rc)
    return np.einsum("bk,bk->b", v, np.linalg.solve(A, v[..., None])[..., 0]) / den


def within_group_test(residuals: dict, covariates: dict, groups, n_perm=199, seed=0) -> dict:
    """Within-group T, family-wise p and chance-corrected gain of every covariate that varies
    within groups: {name: {"T", "p_value", "within_gain", "share"}} (empty when none does)."""
    groups = np.asarray(groups)
    names = [c for c, x in covariates.items() if within_share(np.asarray(x, float), groups) >= MIN_WITHIN_SHARE]
    if not names:
        return {}
    uniq, inv_all = np.unique(groups, return_inverse=True)
    ng = len(uniq)
    obs = {c: 0.0 for c in names}
    null = {c: np.zeros(n_perm) for c in names}
    for c in names:
        x = np.asarray(covariates[c], float)
        for r in residuals.values():
            # rows whose residual or x is missing stay out; x is permuted among the usable rows
            # of each group, by the same keys for every covariate
            ok = np.isfinite(r) & np.isfinite(x)
            if ok.sum() < 4:
                continue
            xs, rs, inv = x[ok], r[ok], inv_all[ok]
            m, s = float(xs.mean()), float(xs.std()) or 1.0
            knots = _knots((xs - m) / s)

            def basis(v):
                return hinge_design(v, m, s, knots)[..., 1:]

            obs[c] += float(_stat(rs, inv, ng, basis(xs)[None])[0])
            per = max(1, BLOCK_CELLS // max(1, len(xs) * (1 + len(knots))))
            for b0 in range(0, n_perm, per):
                bs = range(b0, min(n_perm, b0 + per))
                idx = np.stack([_within_perm(inv, seed, b) for b in bs])
                null[c][b0:b0 + len(bs)] += _stat(rs, inv, ng, basis(xs[idx]))
    nq = max(1, len(residuals))
    mx = np.max(np.stack([null[c] for c in names]), axis=0)
    out = {}
    for c in names:
        mean0 = float(np.mean(null[c]))
        p = (1 + int(np.sum(mx >= obs[c] - 1e-12))) / (n_perm + 1)
        out[c] = {"T": obs[c], "p_value": float(p), "share": within_share(np.asarray(covariates[c], float), groups),
                  "within_gain": float((obs[c] - mean0) / max(nq - mean0, 1e-12))}
    return out

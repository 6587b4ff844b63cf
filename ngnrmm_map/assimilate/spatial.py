"""The correction in space: a fitted variogram and simple kriging (GSTools), one soil class at a time.

The segments' offsets (:mod:`.inversion`) are point data with a known error variance each. The
correction field is modelled as a zero-mean Gaussian field (the prior map is taken as unbiased)
with a stable covariance C(r) = sill exp(-(r / l)^alpha) (GSTools' ``Stable``: exponential at
alpha = 1, Gaussian at 2) whose sill, length scale l, shape alpha and nugget are fitted to the empirical variogram of the offsets, pooled over the soil classes with
pairs only within a class (:func:`fit_variogram`). The nugget beyond the segments' own error
variance counts as error of every segment. Simple kriging with mean 0 and each segment's error
variance (GSTools' ``cond_err``) gives the correction's posterior mean and variance: near the
drives the data's, far from them 0 with the sill's variance, the prior.

A correction does not cross a soil-class boundary: each class is kriged from its own segments
only, and applies to that class's cells. The kriging is evaluated on a coarse lattice of nodes
(spacing a quarter of the range or finer, at most :data:`MAX_NODES` a side) and interpolated
bilinearly onto the grid's cells; segments are merged into square bins of a quarter range
(inverse-variance weighted) when a class has more than :data:`MAX_POINTS` of them, because a
kriging system's cost grows with the square of its points at every node.

GSTools (Mueller et al., GeoStat-Framework, https://geostat-framework.readthedocs.io) is the
geostatistics library of the field's Python stack: variogram estimation and fitting, kriging
with measurement error, conditioned random fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: largest number of kriging points of one class (bins above it)
MAX_POINTS = 300
#: most points of one class the empirical variogram pairs (a seeded sample beyond)
MAX_VARIOGRAM_POINTS = 400
#: largest side of the kriging lattice [nodes]
MAX_NODES = 96
#: largest shape of the stable model: near 2 (Gaussian) the kriging overshoots between data
MAX_ALPHA = 1.5
#: exponential model: practical range (95 % of the sill) over GSTools' len_scale
RANGE_PER_LEN_SCALE = 3.0


def practical_range(len_scale: float, alpha: float) -> float:
    """Distance at which the stable model reaches 95 % of its sill, l 3^(1/alpha) [m]."""
    return float(len_scale) * RANGE_PER_LEN_SCALE ** (1.0 / float(alpha))


@dataclass(frozen=True)
class Variogram:
    """The fitted model: partial sill ``sill`` [%^2], length scale ``len_scale`` [m] (the
    correlation length: the covariance falls to 1/e of the sill there), shape ``alpha``,
    ``nugget`` [%^2], how it was obtained (``fit``: fitted | fixed range | fallback) and the
    empirical bins."""

    sill: float
    len_scale: float
    alpha: float
    nugget: float
    fit: str
    bins: dict

    @property
    def range_m(self) -> float:
        """The practical range [m] (95 % of the sill)."""
        return practical_range(self.len_scale, self.alpha)

    def model(self):
        """The GSTools model (made once: a model's construction costs milliseconds)."""
        import gstools as gs

        m = self.__dict__.get("_model")
        if m is None:
            m = gs.Stable(dim=2, var=max(self.sill, 1e-12), len_scale=self.len_scale, alpha=self.alpha)
            object.__setattr__(self, "_model", m)
        return m

    def describe(self) -> dict:
        return {"model": "stable (GSTools Stable): sill exp(-(r / len_scale)^alpha)", "partial_sill_pct2": self.sill,
                "len_scale_m": self.len_scale, "alpha": self.alpha, "practical_range_m": self.range_m,
                "nugget_pct2": self.nugget, "fit": self.fit, "empirical": self.bins}


def fit_variogram(x, y, value, err_var, cls, *, max_lag: float, min_lag: float, range_m: float | None = None,
                  min_pairs: int = 30) -> Variogram:
    """Fit the exponential variogram of ``value`` at (``x``, ``y``) [m], pairs within a class only.

    ``err_var`` are the values' error variances (the nugget's expected floor), ``range_m`` a fixed
    practical range (None: fitted). Too few pairs for a fit give the fallback: the range a fifth of
    ``max_lag`` and the sill the values' variance beyond their errors.
    """
    import gstools as gs

    edges = np.linspace(0.0, max_lag, 16)
    edges[0] = 0.0
    g_sum = np.zeros(len(edges) - 1)
    n_sum = np.zeros(len(edges) - 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    for c in np.unique(cls):
        sel = cls == c
        if sel.sum() < 3:
            continue
        kw = {"sampling_size": MAX_VARIOGRAM_POINTS, "sampling_seed": 0} if sel.sum() > MAX_VARIOGRAM_POINTS else {}
        _, g, n = gs.vario_estimate((x[sel], y[sel]), value[sel], edges, return_counts=True, **kw)
        g = np.where(n > 0, g, 0.0)
        g_sum += g * n
        n_sum += n
    have = n_sum > 0
    gamma = np.where(have, g_sum / np.maximum(n_sum, 1), np.nan)
    bins = {"lag_m": [round(float(v), 3) for v in centres[have]],
            "gamma_pct2": [float(v) for v in gamma[have]], "pairs": [int(v) for v in n_sum[have]]}
    floor = float(np.mean(err_var)) if len(err_var) else 0.0
    total = float(np.var(value)) if len(value) > 1 else 0.0
    fallback_l = (range_m or max(max_lag / 5.0, min_lag)) / RANGE_PER_LEN_SCALE
    if n_sum.sum() < min_pairs or have.sum() < 3:
        return Variogram(max(total - floor, 0.0), fallback_l, 1.0, floor, "fallback (too few pairs)", bins)
    # a fixed practical range fixes the exponential (alpha 1); else alpha in [1, 2] is fitted, and the
    # range is bounded by the largest lag (beyond it the variogram is not seen)
    l0 = (range_m or max_lag / 2.0) / RANGE_PER_LEN_SCALE
    model = gs.Stable(dim=2, var=max(total, 1e-6), len_scale=l0, alpha=1.25 if range_m is None else 1.0)
    para = {"nugget": True}
    if range_m is not None:
        para.update(len_scale=False, alpha=False)
    lo = max(min_lag, 1e-3) / RANGE_PER_LEN_SCALE
    try:
        model.set_arg_bounds(len_scale=[lo, max_lag / RANGE_PER_LEN_SCALE ** 0.5], alpha=[1.0, MAX_ALPHA],
                             var=[0.0, max(4.0 * total, 1e-6)], nugget=[0.0, max(4.0 * total, 1e-6)])
        model.fit_variogram(centres[have], gamma[have], weights=n_sum[have], max_eval=10000, **para)
    except (RuntimeError, ValueError):
        return Variogram(max(total - floor, 0.0), fallback_l, 1.0, floor, "fallback (fit failed)", bins)
    return Variogram(float(model.var), float(model.len_scale), float(model.alpha), float(model.nugget),
                     "fixed range" if range_m is not None else "fitted", bins)


def _bins(x, y, v, e, side):
    """Inverse-variance means of the points in squares of ``side`` [m]: (x, y, value, error variance)."""
    ix = np.floor(x / side).astype(np.int64)
    iy = np.floor(y / side).astype(np.int64)
    key = ix * 2**31 + iy
    uniq, inv = np.unique(key, return_inverse=True)
    w = 1.0 / e
    sw = np.bincount(inv, w)
    return (np.bincount(inv, w * x) / sw, np.bincount(inv, w * y) / sw, np.bincount(inv, w * v) / sw, 1.0 / sw)


@dataclass
class ClassKriging:
    """Simple kriging of one class's points (already binned)."""

    krige: object
    #: the class's data show no correction (:func:`ngnrmm_map.assimilate.analysis.structure_test`):
    #: the mean is 0, the variance the kriging's
    zero_mean: bool = False

    def __call__(self, x, y):
        """The kriged mean (0 for a class without a correction) and variance at (``x``, ``y``)."""
        x = np.asarray(x, float)
        if len(x) == 0:
            return np.zeros(0), np.zeros(0)
        m, v = (np.asarray(a) for a in self.krige((x, np.asarray(y, float)), return_var=True))
        return (np.zeros_like(m) if self.zero_mean else m), v


def class_kriging(vg: Variogram, x, y, v, e) -> ClassKriging | None:
    """Simple kriging (mean 0) of the points of one class with error variances ``e``; None without points."""
    import gstools as gs

    if len(v) == 0:
        return None
    e = np.asarray(e, float) + max(vg.nugget - float(np.mean(e)), 0.0)
    side = vg.range_m / 4.0
    while len(v) > MAX_POINTS:
        x, y, v, e = _bins(np.asarray(x), np.asarray(y), np.asarray(v), np.asarray(e), side)
        side *= 1.5
    k = gs.krige.Simple(vg.model(), cond_pos=(np.asarray(x, float), np.asarray(y, float)),
                        cond_val=np.asarray(v, float), mean=0.0, cond_err=np.asarray(e, float), pseudo_inv=False)
    return ClassKriging(k)


@dataclass(frozen=True)
class Lattice:
    """The kriging nodes: node (i, j) at (x0 + j dx, y0 - i dy) in the grid's CRS."""

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int

    @classmethod
    def over(cls, bounds, spacing: float, max_nodes: int = MAX_NODES):
        x0, y0, x1, y1 = bounds
        nx = int(min(max_nodes, max(2, np.ceil((x1 - x0) / spacing) + 1)))
        ny = int(min(max_nodes, max(2, np.ceil((y1 - y0) / spacing) + 1)))
        return cls(x0, y1, (x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1), nx, ny)

    def nodes(self):
        jj, ii = np.meshgrid(np.arange(self.nx), np.arange(self.ny))
        return self.x0 + jj.ravel() * self.dx, self.y0 - ii.ravel() * self.dy

    def interpolate(self, field, x, y):
        """Bilinear interpolation of ``field`` (ny, nx) at (``x``, ``y``)."""
        from scipy.ndimage import map_coordinates

        fi = (self.y0 - np.asarray(y, float)) / self.dy
        fj = (np.asarray(x, float) - self.x0) / self.dx
        return map_coordinates(field, [fi.ravel(), fj.ravel()], order=1, mode="nearest").reshape(np.shape(x))


#: largest side of the conditional simulation's lattice [nodes]
MAX_DRAW_NODES = 32
#: Fourier modes of GSTools' randomisation method per realisation (its default is 1000; the stable
#: model's spectrum is sampled numerically, so the modes are most of a realisation's cost)
DRAW_MODES = 200


def conditional_draws(kriging: dict, vg: Variogram, lattice: Lattice, samples: int, seed: int, scale: float):
    """Per class code: ``samples`` conditional realisations of the correction's residual (the
    GSTools conditioned random field minus its kriged mean) at the ``lattice`` nodes, times
    ``scale`` (samples, ny, nx) float32. The residual has the kriging's variance (the sill far from
    the data); ``scale`` = prior sd / sqrt(sill) makes it the prior state's sd far away."""
    import gstools as gs

    xn, yn = lattice.nodes()
    out = {}
    for c, k in sorted(kriging.items()):
        mean = np.asarray(k.krige((xn, yn), return_var=False))
        cond = gs.CondSRF(k.krige, mode_no=DRAW_MODES)
        f = np.empty((samples, lattice.ny, lattice.nx), np.float32)
        for s in range(samples):
            real = cond((xn, yn), seed=int(seed) * 7919 + int(c) * 100003 + s + 1)
            f[s] = (scale * (np.asarray(real) - mean)).reshape(lattice.ny, lattice.nx)
        out[int(c)] = f
    return out

"""From a segment's path averages to a moisture offset: the map's own model, inverted.

The correction is a state, not a patch on the outputs: a moisture offset d [%-points,
gravimetric] added to the map's moisture. For a segment, the map's model (the same cell the
raster pass evaluates, :func:`ngnrmm_map.models.simple_terramechanics.map_cells`) predicts the
logging vehicle's static sinkage and motion-resistance coefficient on every sample's cell at each
offset of a grid (:data:`OFFSETS`, on level ground), and the segment's prediction is their mean
over its samples. With the segment's observed means and standard errors the misfit is
chi2(d) = ((mu - mu(d)) / se_mu)^2 + ((z - z(d)) / se_z)^2. The likelihood exp(-chi2(d)/2) is
rarely Gaussian in d: the database's response to moisture has plateaus and steps, and a dry clay
at rest on its surface predicts no rut at any drier state, so its data say only "not wetter than
this". The segment hands the kriging a least-change Gaussian summary of its likelihood
(:func:`offset_posterior`): over the 1-sigma set I = {d : chi2(d) <= chi2_min + 1}, where I holds
0 the mean is 0 and the sd the distance from 0 to the nearer bound of I (the smallest change the
data would notice); where it does not, the mean m is the likelihood-weighted mean over I and the
sd the larger of I's half-width and |m| / sqrt(chi2(0) - chi2_min), the sd with which a Gaussian
has the likelihood ratio of the data against no offset (a step in the model's response makes I
narrow however weak the evidence; the ratio keeps (m / sd)^2 distributed as chi-square with one
degree of freedom where the map is right). A segment whose model does not respond to moisture at all (I the whole grid)
gets the grid's width as its sd and weighs nothing.

The same misfit, minimised over the offset per segment and summed over a soil polygon, tests the
polygon's class: a class that reproduces no segment's (mu, z) pair at any moisture is the wrong
class (:func:`class_misfit`). The vehicle-as-a-sensor identities give each segment's Bernstein
n and k beside it (:mod:`ngnrmm_map.identify.vehicle_sensor`).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..identify.vehicle_sensor import RunningGear, exponent_from_rut, modulus_from_rut
from ..models.simple_terramechanics import MapChunk, map_cells

#: the moisture offsets a segment is evaluated at [%-points]
OFFSETS = np.round(np.arange(-20.0, 20.0 + 1e-9, 0.5), 6)
#: threads of a prediction over offsets
THREADS = max(1, min(4, os.cpu_count() or 1))
#: the coarser offsets of the class test [%-points]
CLASS_OFFSETS = np.round(np.arange(-20.0, 20.0 + 1e-9, 2.0), 6)


@dataclass(frozen=True)
class SampleCells:
    """The map's state on the cells of the segments' samples (1-D arrays, one per sample) and the
    sample's segment number ``seg`` (0 .. segments - 1)."""

    cls: np.ndarray
    moisture: np.ndarray
    density: np.ndarray
    temperature: np.ndarray
    layer_depth: np.ndarray
    seg: np.ndarray

    def subset(self, keep) -> "SampleCells":
        return SampleCells(*(getattr(self, f.name)[keep] for f in fields(self)))


@dataclass(frozen=True)
class Forward:
    """The logging vehicle on the map: ``db``, ``gear`` (a :class:`~ngnrmm_map.models.gear.Gear`),
    the map's model ``options`` and compiled ``terms``."""

    db: Any
    gear: Any
    options: Any
    terms: Any

    def predict(self, cells: SampleCells, offsets, cls=None):
        """Segment-mean sinkage [m] and motion-resistance coefficient [-] at each offset: arrays
        (offsets, segments). ``cls`` replaces the cells' class (the class test). The offsets are split over
        :data:`THREADS` threads (the kernels release the GIL)."""
        offsets = np.asarray(offsets, float)
        parts = [p for p in np.array_split(np.arange(len(offsets)), min(THREADS, len(offsets))) if len(p)]
        if len(parts) > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(len(parts)) as ex:
                res = list(ex.map(lambda p: self._predict(cells, offsets[p], cls), parts))
            return np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res])
        return self._predict(cells, offsets, cls)

    def _predict(self, cells: SampleCells, offsets, cls=None):
        n, k = len(cells.seg), len(offsets)
        shape = (k, n)
        c = np.broadcast_to(cells.cls if cls is None else np.uint8(cls), shape).astype(np.uint8)
        w = np.maximum(cells.moisture[None, :] + offsets[:, None], 0.0).astype(np.float32)

        def b(a):
            return np.broadcast_to(np.asarray(a, np.float32), shape)
        chunk = MapChunk(c, w, b(cells.density), b(cells.temperature), b(cells.layer_depth), np.zeros(shape, np.float32))
        stack, _ = map_cells(self.db, chunk, self.gear, self.options, self.terms,
                             fields=("sinkage_m", "motion_resistance_coef"))
        nseg = int(cells.seg.max()) + 1 if n else 0
        count = np.bincount(cells.seg, minlength=nseg).astype(float)
        out = np.empty((2, k, nseg))
        for q in range(2):
            v = stack[q].astype(float)
            for j in range(k):
                out[q, j] = np.bincount(cells.seg, weights=v[j], minlength=nseg) / count
        return out[0], out[1]


def misfit(z_pred, mu_pred, segs) -> np.ndarray:
    """chi2 (offsets, segments) of the predictions against the segments' means and errors."""
    return (((segs["mu_soil"].to_numpy() - mu_pred) / segs["mu_soil_se"].to_numpy()) ** 2
            + ((segs["rut_depth_m"].to_numpy() - z_pred) / segs["rut_depth_se_m"].to_numpy()) ** 2)


def offset_posterior(chi2, offsets=OFFSETS):
    """Per segment: the least-change Gaussian summary (mean, sd) of the likelihood exp(-chi2/2)
    (module docstring), the best offset and the smallest chi2 (NaN chi2: a state the model has
    no value for, excluded)."""
    c = np.where(np.isfinite(chi2), chi2, np.inf)
    cols = np.arange(c.shape[1])
    best = np.argmin(c, axis=0)
    cmin = c[best, cols]
    inside = c <= cmin + 1.0
    lo = offsets[np.argmax(inside, axis=0)]
    hi = offsets[len(offsets) - 1 - np.argmax(inside[::-1], axis=0)]
    w = np.where(inside, np.exp(-0.5 * (c - cmin)), 0.0)
    mean_i = (w * offsets[:, None]).sum(axis=0) / w.sum(axis=0)
    step = float(np.min(np.diff(offsets)))
    floor = step / np.sqrt(12.0)
    holds_zero = (lo <= 0.0) & (hi >= 0.0)
    mean = np.where(holds_zero, 0.0, mean_i)
    j0 = int(np.argmin(np.abs(offsets)))
    evidence = np.maximum(c[j0] - cmin, 1.0)
    sd = np.where(holds_zero, np.minimum(-lo, hi), np.maximum(0.5 * (hi - lo), np.abs(mean_i) / np.sqrt(evidence)))
    whole = (lo <= offsets[0]) & (hi >= offsets[-1])
    sd = np.where(whole, offsets[-1] - offsets[0], np.maximum(sd, floor))
    return mean, sd, offsets[best], cmin


def identify_segments(segs, gear: RunningGear, draws: int = 100, seed: int = 0) -> dict:
    """Bernstein n [-] and k [kN/m^(n+2)] per segment from its path averages (n = z/(N L mu) - 1,
    k = W/(2 N b L z^n), L at the mean rut depth), with standard deviations by sampling the means'
    standard errors (normal, seeded). NaN where mu or z is not > 0."""
    mu = segs["mu_soil"].to_numpy()
    z = segs["rut_depth_m"].to_numpy()
    ok = (mu > 0) & (z > 0)

    def nk(m, r):
        L = gear.contact_length(r)
        n = exponent_from_rut(r, m, L, gear.n_axles)
        return n, modulus_from_rut(gear.weight_N, r, n, L, gear.n_axles, gear.width_m)

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # segments with no positive draw: NaN
        n, k = nk(mu, z)
        rng = np.random.default_rng(seed)
        m_d = mu[None, :] + segs["mu_soil_se"].to_numpy()[None, :] * rng.standard_normal((draws, len(mu)))
        z_d = z[None, :] + segs["rut_depth_se_m"].to_numpy()[None, :] * rng.standard_normal((draws, len(mu)))
        good = (m_d > 0) & (z_d > 0)
        n_d, k_d = nk(np.where(good, m_d, np.nan), np.where(good, z_d, np.nan))
        n_sd, k_sd = np.nanstd(n_d, axis=0), np.nanstd(k_d, axis=0)
    nan = np.full(len(mu), np.nan)
    return {"n": np.where(ok, n, nan), "n_sd": np.where(ok, n_sd, nan), "k_kN_m_n2": np.where(ok, k, nan),
            "k_sd_kN_m_n2": np.where(ok, k_sd, nan)}


def class_misfit(forward: Forward, cells: SampleCells, segs, classes, per_segment: bool = False) -> dict:
    """Per class code: the segments' smallest chi2 (each its own offset of :data:`CLASS_OFFSETS`)
    had their cells that class, summed (or per segment with ``per_segment``)."""
    out = {}
    for c in classes:
        z, mu = forward.predict(cells, CLASS_OFFSETS, cls=c)
        chi2 = misfit(z, mu, segs)
        best = np.min(np.where(np.isfinite(chi2), chi2, np.inf), axis=0)
        out[int(c)] = best if per_segment else float(best.sum())
    return out

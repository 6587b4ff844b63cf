"""The assimilation's quicklook: the kriged moisture correction with the drives' segments over it."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def draw_assimilation(folder: Path, a, png: Path, run_id: str | None = None):
    """``assimilation.png``: the correction's mean and sd with the segments, coloured by residual."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..quicklook import read_small

    mean, b, _ = read_small(folder / "correction_moisture_pct_mean.tif", max_side=500)
    sd, _, _ = read_small(folder / "correction_moisture_pct_sd.tif", max_side=500)
    ext = (b.left, b.right, b.bottom, b.top)
    fig = Figure(figsize=(15, 5.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.05, right=0.96, bottom=0.1, top=0.86, wspace=0.35)
    top = float(np.ma.max(np.abs(mean))) if mean.count() else 1.0
    top = max(top, 0.5)
    im = axes[0].imshow(mean, cmap="BrBG_r", vmin=-top, vmax=top, extent=ext, interpolation="nearest")
    fig.colorbar(im, ax=axes[0], shrink=0.8, label="moisture offset [%-points]")
    axes[0].set_title("moisture correction (posterior mean)")
    im = axes[1].imshow(sd, cmap="magma_r", vmin=0, extent=ext, interpolation="nearest")
    fig.colorbar(im, ax=axes[1], shrink=0.8, label="sd [%-points]")
    axes[1].set_title("posterior sd of the correction")
    segs = a.segments
    r = segs["residual_rut_depth_m"].to_numpy() * 1000
    lim = max(float(np.nanmax(np.abs(r))) if len(r) else 1.0, 1.0)
    for ax in axes[:2]:
        ax.plot(segs["x"], segs["y"], ".", color="black", markersize=1.5)
    sc = axes[2].scatter(segs["x"], segs["y"], c=r, cmap="RdBu_r", vmin=-lim, vmax=lim, s=8)
    axes[2].set_xlim(b.left, b.right)
    axes[2].set_ylim(b.bottom, b.top)
    axes[2].set_aspect("equal")
    fig.colorbar(sc, ax=axes[2], shrink=0.8, label="rut depth: logged - prior map [mm]")
    axes[2].set_title(f"segments ({len(segs)}): where the prior map was wrong")
    wrong = [p for p in a.polygons if p["verdict"] == "wrong class"]
    if wrong:
        fig.text(0.5, 0.015, "wrong class: " + "; ".join(f"polygon {p['polygon']} labelled {p['uscs']} fits "
                                                          f"{p['best_class']}" for p in wrong[:4]),
                 ha="center", fontsize=9, color="#b2182b")
    fig.suptitle("assimilation of vehicle logs" + (f"  (run {run_id})" if run_id else ""), fontsize=11)
    fig.savefig(png, dpi=80)

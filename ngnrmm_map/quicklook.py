"""Quicklook PNG of a run's main outputs (read back from the written GeoTIFFs, decimated): GO/NOGO,
speed made good, the limiting factor and, for a stochastic run, P(GO)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio

from .codes import LIMITING_FACTORS
from .io.styles import GO_CLASSES, LIMITING_COLOURS, NOGO_GREY


def read_small(path: Path, max_side=800):
    """Band 1 of ``path`` decimated to at most ``max_side`` cells a side (masked), its bounds and CRS."""
    with rasterio.open(path) as src:
        f = max(1, int(np.ceil(max(src.width, src.height) / max_side)))
        a = src.read(1, out_shape=(max(1, src.height // f), max(1, src.width // f)), masked=True)
        return a, src.bounds, src.crs


def _scale_bar(ax, b):
    """A scale bar of a round length (about a fifth of the width) in the lower left corner."""
    width = b.right - b.left
    length = 10 ** np.floor(np.log10(width / 5))
    length *= 5 if width / 5 >= 5 * length else 2 if width / 5 >= 2 * length else 1
    x0, y0 = b.left + 0.05 * width, b.bottom + 0.06 * (b.top - b.bottom)
    ax.plot([x0, x0 + length], [y0, y0], color="black", linewidth=3, solid_capstyle="butt")
    ax.text(x0 + length / 2, y0 + 0.02 * (b.top - b.bottom), f"{length / 1000:g} km" if length >= 1000 else
            f"{length:g} m", ha="center", va="bottom", fontsize=8,
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1})


def write_quicklook(folder: Path, png: Path, title: str = "", run_id: str | None = None):
    # a bare Figure on the Agg canvas: no pyplot state, no layout solver (a fixed layout is
    # a third of the cost of drawing with constrained_layout)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.figure import Figure

    go, b, crs = read_small(folder / "go_nogo.tif")
    smg, _, _ = read_small(folder / "speed_made_good_kph.tif")
    lf, _, _ = read_small(folder / "limiting_factor.tif")
    stochastic = (folder / "p_go.tif").exists()
    ext = (b.left, b.right, b.bottom, b.top)
    fig = Figure(figsize=(21 if stochastic else 16, 5.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 4 if stochastic else 3)
    fig.subplots_adjust(left=0.04 if stochastic else 0.05, right=0.95 if stochastic else 0.93, bottom=0.1, top=0.88,
                        wspace=0.5)
    cm = ListedColormap([GO_CLASSES[0][1], GO_CLASSES[1][1]])
    im = axes[0].imshow(go, cmap=cm, vmin=-0.5, vmax=1.5, extent=ext, interpolation="nearest")
    cb = fig.colorbar(im, ax=axes[0], ticks=[0, 1], shrink=0.8)
    cb.ax.set_yticklabels(["NOGO", "GO"])
    gf = float(np.ma.mean(go == 1)) if go.count() else float("nan")
    axes[0].set_title(f"GO/NOGO (GO on {100 * gf:.1f}%)")
    # NOGO (0 km/h) in grey below the ramp, not as its slowest colour
    from matplotlib import colormaps
    smg_max = float(smg.max()) if smg.count() else 1.0
    im = axes[1].imshow(smg, cmap=colormaps["viridis"].with_extremes(under=NOGO_GREY), vmin=min(0.01, smg_max / 2),
                        vmax=max(smg_max, 0.02), extent=ext, interpolation="nearest")
    fig.colorbar(im, ax=axes[1], label="km/h (grey: NOGO)", shrink=0.8, extend="min")
    axes[1].set_title("speed made good")
    # only the limiting factors present in the map
    keys = sorted(int(k) for k in np.unique(lf.compressed()) if int(k) in LIMITING_FACTORS) or sorted(LIMITING_FACTORS)
    cmap = ListedColormap([LIMITING_COLOURS[k] for k in keys])
    lf_index = np.ma.masked_array(np.searchsorted(keys, lf.filled(keys[0])), mask=np.ma.getmaskarray(lf))
    norm = BoundaryNorm(np.arange(len(keys) + 1) - 0.5, cmap.N)
    im = axes[2].imshow(lf_index, cmap=cmap, norm=norm, extent=ext, interpolation="nearest")
    cb = fig.colorbar(im, ax=axes[2], ticks=range(len(keys)), shrink=0.8)
    cb.ax.set_yticklabels([LIMITING_FACTORS[k] for k in keys])
    axes[2].set_title("limiting factor")
    if stochastic:
        p, _, _ = read_small(folder / "p_go.tif")
        im = axes[3].imshow(p, cmap=colormaps["RdYlGn"], vmin=0.0, vmax=1.0, extent=ext, interpolation="nearest")
        fig.colorbar(im, ax=axes[3], label="fraction of samples GO", shrink=0.8)
        pm = float(np.ma.mean(p)) if p.count() else float("nan")
        axes[3].set_title(f"P(GO) (mean {pm:.3f})")
    where = crs.to_string() if crs else "no CRS"
    for ax in axes:
        ax.set_xlabel(f"easting [m], {where}")
        _scale_bar(ax, b)
        ax.ticklabel_format(style="plain")
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("northing [m]")
    fig.suptitle(title)
    fig.savefig(png, dpi=90, metadata={"run_id": run_id} if run_id else None)


#: the outputs the quicklook reads (the run draws it once those it writes are COGs; P(GO) for a
#: stochastic run)
DRAWN = ("go_nogo.tif", "speed_made_good_kph.tif", "limiting_factor.tif", "p_go.tif")

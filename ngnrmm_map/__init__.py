"""ngnrmm-map: Simple Terramechanics mobility maps (GO/NOGO, speed made good) from GIS rasters.

The per-cell physics lives in :mod:`ngnrmm_map.physics` and :mod:`ngnrmm_map.model`; the raster
pipeline (:mod:`ngnrmm_map.pipeline`) and the table tools (:mod:`ngnrmm_map.table`) both call it.
"""

__version__ = "0.1.0"

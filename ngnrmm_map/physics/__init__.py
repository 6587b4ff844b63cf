"""Reduced-order Simple Terramechanics physics: pure, vectorised functions of arrays.

SI units inside (m, N, Pa, rad) unless a name says otherwise. Every function works unchanged on
scalars and numpy arrays (and hence inside dask ``map_blocks``).
"""
from .pressure_sinkage import (  # noqa: F401
    bernstein_pressure, bekker_pressure, reece_pressure, bekker_k, reece_k,
    two_layer_pressure, two_layer_pressure_integral, wong_unload_stiffness,
)
from .shear import (  # noqa: F401
    janosi_hanamoto_stress, wheel_thrust, slip_factor, mix_shear_by_tread,
    firm_surface_traction_coef,
)
from .wheel import contact_length, solve_sinkage, compaction_resistance_coef  # noqa: F401

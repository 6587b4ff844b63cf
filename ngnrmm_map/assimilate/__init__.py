"""Vehicle logs back onto the map: path-average segments, the identified soil state, its
spatial correction and a re-mapped run (docs/assimilation.md).

:func:`assimilate` is the command's library function; :mod:`.logs` reads the logs,
:mod:`.segments` averages them along the path, :mod:`.inversion` turns a segment into a moisture
offset with the map's own model, :mod:`.spatial` fits the variogram and krigs (GSTools),
:mod:`.analysis` puts these together and :mod:`.folder` writes the new run folder.
"""

from .folder import assimilate

__all__ = ["assimilate"]

"""Exceptions. One root, specific subclasses; only the CLI turns them into messages and exit codes."""


class NgnrmmError(Exception):
    """Root of every error this package raises on purpose."""


class ConfigError(NgnrmmError):
    """A run, vehicle or model configuration is missing, malformed or inconsistent."""


class InputError(NgnrmmError):
    """An input file or layer cannot be used (missing, unreadable, no CRS, out of range ...).

    The message names the file, the layer and the problem.
    """

    def __init__(self, problem: str, *, path=None, layer=None):
        self.path = None if path is None else str(path)
        self.layer = layer
        self.problem = problem
        where = []
        if layer is not None:
            where.append(f"layer '{layer}'")
        if path is not None:
            where.append(f"file '{path}'")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + problem)


class UnknownSoilClassError(InputError):
    """A soil class code or name is not in the code table."""


class GridError(NgnrmmError):
    """The target grid cannot be built, or an input does not overlap it."""


class DatabaseError(NgnrmmError):
    """The soil database file is malformed or does not cover a needed class."""


class OutputError(NgnrmmError):
    """An output cannot be written (folder not writable, disk full, file-size limit, failed move).

    Whatever was in the output folder before stays as it was.
    """


class OutputExistsError(OutputError):
    """An output exists and --overwrite was not given."""


class OutputLockedError(OutputError):
    """Another process holds the lock of the output folder."""

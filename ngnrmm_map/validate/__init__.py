"""validate: find the model's blind spot in measured data, extend the model, measure the gain."""

from .core import MEASURED, extension_specs, validate_frame, validate_steps  # noqa: F401
from .run import validate_file  # noqa: F401

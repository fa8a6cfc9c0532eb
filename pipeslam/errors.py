"""The errors pipeslam raises.

Library code raises one of these with a message that names the file, topic,
key or shape at fault; only the command line turns them into one line on
stderr and exit code 2.  Third-party failures are caught at the boundary and
re-raised as one of these (``raise InputError(...) from err``).
"""

from __future__ import annotations

__all__ = ["ConfigError", "EstimationError", "InputError", "PipeslamError"]


class PipeslamError(Exception):
    """Base of every error pipeslam raises on purpose."""


class ConfigError(PipeslamError):
    """A configuration file, key or value is wrong (typo, bad type, contradiction)."""


class InputError(PipeslamError):
    """A mission, cloud or truth file cannot be read or holds unusable data."""


class EstimationError(PipeslamError):
    """The estimator cannot produce a result from the data it was given."""

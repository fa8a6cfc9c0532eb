"""`pipeslam eval` (not yet implemented)."""

from __future__ import annotations

from pipeslam.errors import PipeslamError


def command() -> None:
    """Not yet implemented."""
    raise PipeslamError("'eval' is not implemented yet")

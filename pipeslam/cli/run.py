"""`pipeslam run` (not yet implemented)."""

from __future__ import annotations

from pipeslam.errors import PipeslamError


def command() -> None:
    """Not yet implemented."""
    raise PipeslamError("'run' is not implemented yet")

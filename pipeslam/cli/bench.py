"""`pipeslam bench` (not yet implemented)."""

from __future__ import annotations

from pipeslam.errors import PipeslamError


def command() -> None:
    """Not yet implemented."""
    raise PipeslamError("'bench' is not implemented yet")

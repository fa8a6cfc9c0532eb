"""`pipeslam demo` (not yet implemented)."""

from __future__ import annotations

from pipeslam.errors import PipeslamError


def command() -> None:
    """Not yet implemented."""
    raise PipeslamError("'demo' is not implemented yet")

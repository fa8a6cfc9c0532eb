"""Handing freed heap memory back to the operating system.

A long mission's estimator keeps ~10⁴ keyframes' map points as small arrays
(~10 kB each).  Once :meth:`~pipeslam.estimation.slam.PipeSlam.finish` has
placed them into the one map array they are freed, but glibc's allocator
keeps small freed blocks inside its heap, so the process's resident memory
would still count them (~0.3 GB on a 1 km ring mission) while the analysis
allocates its own.  glibc's ``malloc_trim(0)`` returns every wholly free page
of the heap to the system; where the C library has no such call (macOS, musl)
nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
from functools import cache
from typing import Any

__all__ = ["release_free_memory"]

log = logging.getLogger(__name__)


@cache
def _malloc_trim() -> Any:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):
        return None


def release_free_memory() -> bool:
    """Return the heap's free pages to the system (glibc ``malloc_trim(0)``); True if it released any."""
    trim = _malloc_trim()
    if trim is None:
        log.debug("no malloc_trim in this C library: freed heap memory stays with the process")
        return False
    return bool(trim(0))

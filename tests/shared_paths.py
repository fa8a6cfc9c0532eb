"""Where the real recordings by others (``shared/data/real``) live, read in place.

The repository normally sits beside ``shared/`` (``<repo>/../shared``); a git worktree
or a checkout deeper in the tree finds it in the nearest ancestor that has it.
``PIPESLAM_SHARED_DATA`` overrides both.
"""

from __future__ import annotations

import os
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]


def _find_real_data() -> Path:
    override = os.environ.get("PIPESLAM_SHARED_DATA")
    if override:
        return Path(override)
    for ancestor in _REPO.parents:
        candidate = ancestor / "shared" / "data" / "real"
        if candidate.is_dir():
            return candidate
    return _REPO.parent / "shared" / "data" / "real"


REAL_DATA: Path = _find_real_data()

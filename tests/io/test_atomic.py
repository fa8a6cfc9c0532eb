"""Atomic writes: all or nothing, and the file mode a plain open() would give."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from pipeslam.io.atomic import atomic_write, write_json, write_text


def test_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "report.json"
    write_json(target, {"ok": 1})
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("{half")
        raise RuntimeError("crash in the middle")
    assert target.read_text().strip().startswith("{")
    assert '"ok": 1' in target.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_mode_follows_the_umask(tmp_path: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    path = write_text(tmp_path / "a.txt", "x")
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_json_writes_non_finite_numbers_as_null(tmp_path: Path) -> None:
    path = write_json(tmp_path / "n.json", {"a": float("nan"), "b": [1.0, float("inf")]})
    assert path.read_text().replace(" ", "").replace("\n", "") == '{"a":null,"b":[1.0,null]}'

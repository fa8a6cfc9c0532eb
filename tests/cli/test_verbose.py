"""`pipeslam -v`: pipeslam's own debug messages, not the plotting libraries'."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import pytest

from pipeslam.cli.app import main


@pytest.fixture
def restored_logging() -> Iterator[None]:
    """The CLI reconfigures the root logger; give the next test the one it had."""
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


@pytest.mark.usefixtures("restored_logging")
def test_verbose_logs_pipeslam_debug_but_not_matplotlib(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "no-such-mission"
    assert main(["-v", "info", str(missing)]) == 2
    assert logging.getLogger("pipeslam").getEffectiveLevel() == logging.DEBUG
    assert logging.getLogger("matplotlib").getEffectiveLevel() == logging.WARNING
    assert "no-such-mission" in capsys.readouterr().err

"""report.html in a real headless browser: every plot decodes and the page renders."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.config import PipeslamConfig
from pipeslam.report import write_run_outputs

_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name) or (
            f"/usr/bin/{name}" if Path(f"/usr/bin/{name}").exists() else None
        )
        if found:
            return found
    message = "no chromium found (apt-get install -y chromium) to render report.html"
    if os.environ.get("PIPESLAM_REQUIRE_BROWSER") == "1":  # set by `scripts/setup.sh test`
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    pipe = make_pipe_cloud(
        length_m=3.0,
        radius_m=0.15,
        density_per_cm2=1.0,
        seed=31,
        defects=[SyntheticDefect("dent", 1.5, 120.0, 0.01, 0.25, 45.0)],
    )
    products = pipe.to_products()
    config = PipeslamConfig()
    out = tmp_path_factory.mktemp("browser")
    write_run_outputs(out, products, analyze(products, config), config)
    return out / "report.html"


def test_every_image_decodes_in_chromium(report, tmp_path):
    browser = _chromium()
    result = subprocess.run(
        [
            browser,
            *_FLAGS,
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=5000",
            "--dump-dom",
            report.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    match = re.search(r'<body[^>]*data-images="(\d+)/(\d+)"', result.stdout)
    assert match, f"no data-images attribute on <body>; chromium stderr: {result.stderr[-500:]}"
    total, decoded = int(match.group(1)), int(match.group(2))
    n_img = len(re.findall(r"<img ", report.read_text()))
    assert total == n_img == 5
    assert decoded == total

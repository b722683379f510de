"""The suite in a real viewer (scripts/viewer-check.sh): Foxglove Studio 1.48 in headless
Chromium, live and from the recorded bag.

It takes about three minutes (a free-running bring-up to 75 s of sim time) and installs its
tools on first use, so it runs only when asked: ``SNAKE_VIEWER_CHECK=1``, with npm and Chromium
present (it skips otherwise). ``make viewer-check`` runs the same script directly.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")


@pytest.mark.timeout(900)
def test_viewer_check_live_and_bag(tmp_path: Path) -> None:
    if shutil.which("npm") is None or shutil.which("node") is None:
        pytest.skip("npm/node are not installed")
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"Chromium is not installed ({CHROMIUM})")
    if os.environ.get("SNAKE_VIEWER_CHECK") != "1":
        pytest.skip("takes minutes: set SNAKE_VIEWER_CHECK=1 (or run make viewer-check)")
    out = tmp_path / "viewer-check"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "viewer-check.sh"), str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    for phase in ("live", "bag-view"):
        assert (out / phase / "report.json").is_file()
        assert list((out / phase).glob("*-3d.png")), phase

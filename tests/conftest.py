"""Fixtures shared by every test folder: one headless Chromium for the whole session.

Playwright cannot run two sync sessions in one process, so the dashboard's and the viewer's
browser tests share this one. Chromium is Debian's (never downloaded); WebGL goes through
SwiftShader so viser's canvas renders without a GPU.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import settings

from browser_support import CHROMIUM, CHROMIUM_ARGS

# Under CI=true every property test draws the same examples on every run and keeps no example
# database, so no CI run is decided by chance; locally hypothesis keeps exploring new examples
# and replays its failures from .hypothesis/. Loaded here, before the test modules are imported, so every
# @settings(...) in them inherits it.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI", "").lower() == "true":
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def browser():
    """Headless Debian Chromium, skipped only where it is not installed (CI installs it)."""
    if not (shutil.which(CHROMIUM) or Path(CHROMIUM).exists()):
        pytest.skip(f"no Chromium at {CHROMIUM} (.ci/run installs Debian's chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def pytest_collection_modifyitems(items) -> None:
    """Every test that drives Chromium is marked `browser`, marked by hand or not, so
    `make test-fast` (-m "not browser and not docker") never starts one."""
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.browser)

"""The dashboard's "Export controller (C)" buttons: the Tune view's exports the loaded preset (and is
disabled once the sliders leave it), the job page's exports a completed job's best; each download
is captured, unzipped and built with `make` (no warnings); a refused export shows its message."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from dashboard_support import create_job, open_dashboard, screenshot, wait_job

pytestmark = pytest.mark.browser

EXPECTED = {"helitune_controller.c", "helitune_controller.h", "params.h", "Makefile", "README.md"}


def unpack_and_build(path: Path, tmp_path: Path) -> tuple[str, dict[str, str]]:
    """(folder, {relative path: text}) of a downloaded export, after `make` built it with no warning."""
    with zipfile.ZipFile(path) as archive:
        names = [n for n in archive.namelist() if not n.endswith("/")]
        folders = {n.split("/", 1)[0] for n in names}
        assert len(folders) == 1, names
        folder = folders.pop()
        files = {n.split("/", 1)[1]: archive.read(n).decode() for n in names}
        archive.extractall(tmp_path)
    assert EXPECTED <= set(files), sorted(files)
    if not shutil.which("make") or not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no `make` or C compiler (cc/gcc) on this machine: the export's build is not checked")
    done = subprocess.run(["make", "-C", str(tmp_path / folder)], capture_output=True, text=True, timeout=300)
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    assert not [line for line in output.splitlines() if "warning" in line.lower()], output
    return folder, files


def test_the_tune_view_exports_the_loaded_preset(page, console, tmp_path):
    open_dashboard(page, "/tune")
    button = page.locator("#t-export")
    page.wait_for_function("() => document.querySelector('#t-export')?.dataset.target.includes('/presets/')")
    preset = page.input_value("#t-preset")
    profile = page.input_value("#t-profile")
    assert button.is_enabled() and preset in button.get_attribute("data-target")
    with page.expect_download(timeout=120_000) as info:
        button.click()
    download = info.value
    assert download.suggested_filename.endswith(".zip")
    folder, files = unpack_and_build(Path(download.path()), tmp_path)
    assert download.suggested_filename == f"{folder}.zip"
    assert preset in folder or preset in files["params.h"] + files["README.md"]
    page.wait_for_function("() => document.querySelector('#t-export-note').textContent.startsWith('Saved ')")
    # another profile than the preset's: the service refuses it, and the error box says why
    other = page.eval_on_selector("#t-profile", "(s, own) => [...s.options].map((o) => o.value)"
                                  ".find((v) => v !== own)", profile)
    console.allow(r"status of 422")
    page.select_option("#t-profile", other)
    page.click("#t-export")
    errors = page.locator("#tune-errors")
    errors.wait_for(state="visible", timeout=120_000)
    assert "profile" in errors.inner_text() and "failed" in errors.inner_text()
    screenshot(page, "export-tune-refused")
    # edited sliders match no preset: nothing to export, and the title says why
    page.fill("#p-num-K_eps", "21.123")
    page.wait_for_function("() => document.querySelector('#t-export').disabled")
    assert "no longer match" in button.get_attribute("title")


def test_the_job_page_exports_a_completed_jobs_best(page, api, tmp_path):
    job = wait_job(api, create_job(api, iterations=3, population=8, seed=5, label="export me")["id"])
    assert job["status"] == "completed"
    open_dashboard(page, f"/jobs/{job['id']}")
    button = page.locator("#analysis-export-c")
    page.wait_for_function("() => !document.querySelector('#analysis-export-c').disabled")
    with page.expect_download(timeout=120_000) as info:
        button.click()
    download = info.value
    folder, files = unpack_and_build(Path(download.path()), tmp_path)
    assert download.suggested_filename == f"{folder}.zip"
    assert re.search(rf'"job": {job["id"]}\b', files["params.h"]), files["params.h"][:2000]
    page.wait_for_function("() => document.querySelector('#analysis-status').textContent.startsWith('Saved ')")
    screenshot(page, "export-job-page")

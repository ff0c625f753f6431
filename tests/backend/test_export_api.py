"""GET /api/presets/{name}/export and GET /api/jobs/{id}/export: heli_core.export's zip of C sources,
served as an attachment, unzipped and built with `make` here (no warnings); and their refusals."""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from .conftest import long_job, tiny_job

EXPECTED = {"helitune_controller.c", "helitune_controller.h", "params.h", "Makefile", "README.md"}


def unpack(content: bytes, tmp_path: Path) -> tuple[str, dict[str, str], Path]:
    """(folder, {relative path: text}, the folder on disk) of an export's zip: one folder holding everything."""
    with zipfile.ZipFile(io.BytesIO(content)) as archive:
        names = [n for n in archive.namelist() if not n.endswith("/")]
        folders = {n.split("/", 1)[0] for n in names}
        assert len(folders) == 1 and all("/" in n for n in names), names
        folder = folders.pop()
        files = {n.split("/", 1)[1]: archive.read(n).decode() for n in names}
        archive.extractall(tmp_path)
    return folder, files, tmp_path / folder


def build(directory: Path) -> str:
    """`make -C directory`: asserts it succeeds with no warning line; returns its output."""
    if not shutil.which("make") or not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no `make` or C compiler (cc/gcc) on this machine: the export's build is not checked")
    done = subprocess.run(["make", "-C", str(directory)], capture_output=True, text=True, timeout=300)
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    warnings = [line for line in output.splitlines() if "warning" in line.lower()]
    assert not warnings, output
    return output


def attachment_name(response) -> str:
    disposition = response.headers["content-disposition"]
    assert disposition.startswith("attachment; filename=") and disposition.endswith('.zip"'), disposition
    return disposition.split('filename="', 1)[1][:-len('.zip"')]


def test_a_preset_exports_as_a_zip_of_c_sources_that_builds(client, tmp_path):
    response = client.http.get("/api/presets/rig_mpso/export", timeout=120)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["x-content-type-options"] == "nosniff"  # the service's headers, as on every route
    folder, files, directory = unpack(response.content, tmp_path)
    assert attachment_name(response) == folder and "rig_mpso" in folder
    assert EXPECTED <= set(files), sorted(files)
    assert "rig_mpso" in files["params.h"] + files["README.md"]
    build(directory)
    # its own profile, named, is the same export
    same = client.http.get("/api/presets/rig_mpso/export?profile=rig", timeout=120)
    assert same.status_code == 200 and unpack(same.content, tmp_path / "again")[1] == files


def test_a_pid_preset_exports_too(client, tmp_path):
    response = client.http.get("/api/presets/pid_rig/export", timeout=120)
    assert response.status_code == 200, response.text
    folder, files, directory = unpack(response.content, tmp_path)
    assert EXPECTED <= set(files) and "pid_rig" in files["params.h"] + files["README.md"]
    build(directory)


def test_an_unknown_preset_is_404_naming_it(client):
    response = client.http.get("/api/presets/table9/export")
    assert response.status_code == 404, response.text
    assert "table9" in response.json()["detail"] and "rig_mpso" in response.json()["detail"]


def test_a_profile_the_preset_was_not_tuned_on_is_422_at_profile(client):
    response = client.http.get("/api/presets/rig_mpso/export?profile=paper", timeout=120)
    assert response.status_code == 422, response.text
    [error] = response.json()["detail"]
    assert error["loc"][-1] == "profile" and error["msg"].startswith("profile:"), error
    assert "rig" in error["msg"] and "paper" in error["msg"]
    # a name no profile has is the query's own 422
    bad = client.http.get("/api/presets/rig_mpso/export?profile=moon")
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["query", "profile"]


def test_a_completed_job_exports_its_best_parameters(client, server, tmp_path):
    job = client.wait_finished(client.submit(tiny_job(iterations=3, seed=83))["id"])
    assert job["status"] == "completed" and job["best_params"]
    response = client.http.get(f"/api/jobs/{job['id']}/export", timeout=120)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    folder, files, directory = unpack(response.content, tmp_path)
    assert attachment_name(response) == folder
    assert EXPECTED <= set(files), sorted(files)
    assert re.search(rf'"job": {job["id"]}\b', files["params.h"]), files["params.h"][:2000]  # its source names it
    build(directory)
    # `helitune export --job N` reads the same job from the service's SQLite file: the same files
    cli = subprocess.run([sys.executable, "-c", "from backend.cli import main; main()", "export", "--job",
                          str(job["id"]), "--database", str(server.settings.database), "--out", str(tmp_path / "cli")],
                         capture_output=True, text=True, timeout=300)
    assert cli.returncode == 0, cli.stderr
    assert {p.name: p.read_text() for p in (tmp_path / "cli").iterdir()} == files
    missing = subprocess.run([sys.executable, "-c", "from backend.cli import main; main()", "export", "--job",
                              "999999", "--database", str(server.settings.database), "--out", str(tmp_path / "none")],
                             capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "job 999999 not found" in missing.stderr


def test_an_unfinished_job_is_409_and_a_cancelled_one_too(client):
    job = client.submit(long_job(seed=84))
    try:
        response = client.http.get(f"/api/jobs/{job['id']}/export")
        assert response.status_code == 409, response.text
        assert "must finish first" in response.json()["detail"]
    finally:
        assert client.http.delete(f"/api/jobs/{job['id']}").status_code == 200
    cancelled = client.wait_finished(job["id"])
    assert cancelled["status"] == "cancelled"
    response = client.http.get(f"/api/jobs/{job['id']}/export")
    assert response.status_code == 409 and "only a completed job" in response.json()["detail"]


def test_an_unknown_job_is_404(client):
    response = client.http.get("/api/jobs/999999/export")
    assert response.status_code == 404 and response.json() == {"detail": "job 999999 not found"}

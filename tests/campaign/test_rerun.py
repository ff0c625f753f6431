"""Safe reruns: a campaign folder remembers its configuration. A rerun with other runs or
algorithms is refused (exit 2, the field named, nothing written); --extend adds runs and
algorithms and drops none; --report-only never shrinks the campaign."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from heli_core.campaign import CampaignConfig
from heli_core.campaign.runner import prepare_folder, write_json_atomic
from heli_core.cli import main

TINY = ["--iterations", "2", "--population", "6", "--option", "t_final=1", "--seed", "3", "--workers", "1"]


def state(folder: Path) -> dict[str, bytes]:
    """Every file the campaign keeps (configuration, runs, report) with its bytes."""
    names = ["campaign.json", "report.md", "tables.json"]
    return {**{n: (folder / n).read_bytes() for n in names},
            **{p.name: p.read_bytes() for p in sorted((folder / "runs").glob("*.json"))}}


def tables(folder: Path) -> dict:
    return json.loads((folder / "tables.json").read_text())


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    out = tmp_path_factory.mktemp("rerun") / "c"
    assert main(["campaign", "--algorithms", "mpso,pso", "--runs", "2", *TINY, "--out", str(out)]) == 0
    return out


@pytest.fixture()
def folder(original, tmp_path):
    copy = tmp_path / "c"
    shutil.copytree(original, copy)
    return copy


@pytest.mark.parametrize("args, field", [
    (["--algorithms", "mpso", "--runs", "2"], "algorithms"),
    (["--algorithms", "mpso,pso", "--runs", "1"], "runs"),
    (["--algorithms", "mpso,pso,de", "--runs", "2"], "algorithms"),
    (["--algorithms", "mpso,pso", "--runs", "3"], "runs"),
])
def test_a_rerun_with_another_plan_is_refused_and_changes_nothing(folder, capsys, args, field):
    before = state(folder)
    assert main(["campaign", *args, *TINY, "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {field}: ") and "holds a campaign of 2 run(s) x 2 algorithm(s)" in err
    assert "--extend" in err
    assert state(folder) == before


def test_extend_adds_runs_and_an_algorithm_and_keeps_every_run(folder, capsys):
    before = state(folder)
    assert main(["campaign", "--algorithms", "de", "--runs", "3", *TINY, "--extend", "--out", str(folder)]) == 0
    config = CampaignConfig.from_dict(json.loads((folder / "campaign.json").read_text()))
    assert (config.runs, config.algorithms) == (3, ("mpso", "pso", "de"))
    runs_after = {p.name for p in (folder / "runs").glob("*.json")}
    assert runs_after == {f"{a}-{r}.json" for a in ("mpso", "pso", "de") for r in range(3)}
    for name in (f"{a}-{r}.json" for a in ("mpso", "pso") for r in range(2)):  # kept as they were
        assert (folder / "runs" / name).read_bytes() == before[name]
    assert tables(folder)["runs_found"] == {"mpso": 3, "pso": 3, "de": 3}
    assert "4 finished runs kept, 5 to run" in capsys.readouterr().out


def test_extend_with_a_smaller_plan_drops_nothing(folder):
    before = state(folder)
    assert main(["campaign", "--algorithms", "pso", "--runs", "1", *TINY, "--extend", "--out", str(folder)]) == 0
    assert (folder / "campaign.json").read_bytes() == before["campaign.json"]
    assert tables(folder)["runs_found"] == {"mpso": 2, "pso": 2}


def test_extend_still_refuses_other_settings(folder, capsys):
    before = state(folder)
    args = ["campaign", "--algorithms", "mpso,pso", "--runs", "3", "--iterations", "5", *TINY[2:], "--extend"]
    assert main([*args, "--out", str(folder)]) == 2
    assert capsys.readouterr().err.startswith("error: iterations: ")
    assert state(folder) == before


def test_report_only_never_shrinks_the_campaign(folder, capsys):
    before = state(folder)
    assert main(["campaign", "--report-only", "--algorithms", "mpso", "--runs", "1", "--out", str(folder)]) == 0
    assert (folder / "campaign.json").read_bytes() == before["campaign.json"]
    assert tables(folder)["runs_found"] == {"mpso": 2, "pso": 2}
    assert "note:" not in capsys.readouterr().err


def test_run_files_outside_the_plan_are_named_not_silently_dropped(folder, capsys):
    """A folder whose campaign.json an older version shrank: the report says what it leaves out."""
    small = CampaignConfig.from_dict(json.loads((folder / "campaign.json").read_text()))
    write_json_atomic(folder / "campaign.json", {**small.to_dict(), "runs": 1})
    assert main(["campaign", "--report-only", "--out", str(folder)]) == 0
    err = capsys.readouterr().err
    assert "note: 2 finished run file(s)" in err and "mpso-1" in err
    assert "2 finished run file(s)" in (folder / "report.md").read_text()


def test_prepare_folder_returns_the_folders_campaign_for_the_same_settings(tmp_path):
    config = CampaignConfig(runs=2, iterations=2, population=6, algorithms=("mpso",), quick=False)
    prepare_folder(config, tmp_path)
    written = (tmp_path / "campaign.json").stat().st_mtime_ns
    again = prepare_folder(CampaignConfig(runs=2, iterations=2, population=6, algorithms=("mpso",), quick=True),
                           tmp_path)
    assert again == config and (tmp_path / "campaign.json").stat().st_mtime_ns == written

"""Issue 27 items 1 and 5: `helitune export` writes a folder that builds with no warning under
-Wall -Wextra -pedantic, whose params.h holds exactly the kernel's constants and names its source,
and whose `make check` replays the kernel's recorded run and says whether the outputs are the same
(and fails when they are not)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import zipfile
import io
from pathlib import Path

import numpy as np
import pytest

from heli_core.cli import main as core_main
from heli_core.decision import ParameterError, dict_from_vector, get_preset
from heli_core.export import ExportError, controller_config, export_for_params, export_for_preset
from heli_core.export.native import NativeController
from heli_core.kernel import atan2_right, cos_poly, exp_poly
from heli_core.export.controller import atan2_right as py_atan2, cos_poly as py_cos, exp_poly as py_exp
from heli_core.options import options_for_profile

needs_make = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None,
                                reason="no make or cc on PATH: .ci/run installs them")


def _make(folder: Path, *target: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "-C", str(folder), *target], capture_output=True, text=True)


@needs_make
def test_cli_export_builds_without_warnings_and_replays_as_the_kernel(tmp_path, capsys) -> None:
    out = tmp_path / "export_x"
    assert core_main(["export", "--preset", "rig_mpso", "--profile", "rig", "--out", str(out)]) == 0
    assert "bounded in 4 of 4 scenarios" in capsys.readouterr().out
    built = _make(out)
    assert built.returncode == 0, built.stderr
    assert "warning" not in (built.stdout + built.stderr).lower()
    assert "-Wall -Wextra -pedantic" in built.stdout  # the flags the issue names are the ones used
    checked = _make(out, "check")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "SAME as the kernel (largest 0;" in checked.stdout
    assert "2001 samples" in checked.stdout


@needs_make
def test_replay_check_fails_when_an_output_differs(tmp_path) -> None:
    export_for_preset("pid_rig").write(tmp_path)
    csv = (tmp_path / "replay.csv").read_text().splitlines()
    fields = csv[500].split(",")
    fields[14] = float.hex(float.fromhex(fields[14]) * (1 + 1e-9) + 1e-12)  # v1 at sample 499, moved
    csv[500] = ",".join(fields)
    (tmp_path / "replay.csv").write_text("\n".join(csv) + "\n")
    checked = _make(tmp_path, "check")
    assert checked.returncode != 0
    assert "DIFFERENT" in checked.stdout


def test_params_header_holds_the_kernel_constants_exactly() -> None:
    export = export_for_preset("rig_mpso")
    header = export.files["params.h"]
    config = controller_config("rig_mpso", "fuzzy", options_for_profile("rig"))
    coef_block = header[header.index(".coef = {"):header.index("}, \\\n    .eta")]
    coef = [float.fromhex(v) for v in re.findall(r"-?0x[0-9a-f.]+p[+-]\d+", coef_block)]
    assert coef[:config.n_coef] == list(config.coef)
    assert float.fromhex(re.search(r"\.sample_time = (\S+),", header).group(1)) == 0.001
    assert float.fromhex(re.search(r"\.thrust_max = (\S+),", header).group(1)) == config.thrust_max
    assert '"preset": "rig_mpso"' in header and "disturbance_rig" in header  # source and figures named
    data = json.loads(export.files["params.json"])
    assert data["parameters"] == dict_from_vector(get_preset("rig_mpso"))
    assert set(data["figures"]["exported"]) == {"nominal", "mass_0_9", "mass_1_1", "disturbance_rig"}


def test_figures_are_the_kernels() -> None:
    """params.json's figures are the kernel's own runs of the exported (sampled) controller."""
    from heli_core.simulate import simulate

    export = export_for_preset("helitune_de")
    data = json.loads(export.files["params.json"])
    sampled = options_for_profile("paper", {"controller_rate_hz": 1000.0})
    for scenario, row in data["figures"]["exported"].items():
        assert row["rmse"] == simulate("helitune_de", scenario, sampled).rmse
    for scenario, row in data["figures"]["tuned"].items():  # tuned continuous: both sets recorded
        assert row["rmse"] == simulate("helitune_de", scenario, options_for_profile("paper")).rmse


def test_zip_holds_the_folder() -> None:
    export = export_for_preset("pid_baseline")
    with zipfile.ZipFile(io.BytesIO(export.zip_bytes())) as archive:
        names = set(archive.namelist())
    assert {f"helitune_pid_baseline/{n}" for n in ("helitune_controller.c", "helitune_controller.h", "params.h",
                                                   "params.json", "Makefile", "README.md", "replay.c",
                                                   "replay.csv", "sfun_helitune.c")} == names


def test_a_diverging_controller_is_flagged(capsys, tmp_path) -> None:
    assert core_main(["export", "--preset", "paper_mpso", "--out", str(tmp_path / "p")]) == 0
    printed = capsys.readouterr().out
    assert "warning: It diverged in" in printed and "do not fly it" in printed
    assert "## Before you fly" in (tmp_path / "p" / "README.md").read_text()
    bounded = export_for_preset("rig_mpso").files["README.md"]
    assert "diverged" not in bounded.split("## Before you fly")[1].split("## Build")[0]
    assert "the limits clip its commands, in up to" in bounded  # its demand is beyond the rotors


def test_bad_requests_name_their_field(tmp_path, capsys) -> None:
    with pytest.raises(ExportError) as err:
        export_for_preset("rig_mpso", "paper")
    assert err.value.field == "profile" and "'rig'" in str(err.value)
    with pytest.raises(ParameterError) as err:
        export_for_preset("no_such")
    assert err.value.field == "preset"
    with pytest.raises(ExportError) as err:
        export_for_params("rig_mpso", "fuzzy", options_for_profile("rig"), {"name": "x"}, replay_seconds=30.0)
    assert err.value.field == "replay_seconds"
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    assert core_main(["export", "--preset", "rig_mpso", "--out", str(tmp_path / "full")]) == 2
    assert "out:" in capsys.readouterr().err
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"  # nothing overwritten
    assert core_main(["export", "--preset", "rig_mpso", "--option", "dt=0.002", "--out", str(tmp_path / "o")]) == 2
    assert "option:" in capsys.readouterr().err


def test_cli_exports_a_params_file(tmp_path, capsys) -> None:
    params = tmp_path / "mine.json"
    params.write_text(json.dumps({"params": dict_from_vector(get_preset("rig_mpso"))}))
    out = tmp_path / "mine"
    assert core_main(["export", "--params", str(params), "--profile", "rig", "--option", "t_final=5",
                      "--out", str(out)]) == 0
    data = json.loads((out / "params.json").read_text())
    assert data["options_exported"]["t_final"] == 5.0 and data["source"]["params_file"] == str(params)


def test_arithmetic_is_the_kernels_bit_for_bit(c_libraries) -> None:
    """exp, cos and atan2 of the C file and of the Python port against the kernel's, on the ranges
    the controller uses and beyond (the exponent's clamps, the quadrants, atan2's five ranges)."""
    rng = np.random.default_rng(3)
    c = NativeController(c_libraries["-O2"], controller_config("rig_mpso", "fuzzy", options_for_profile("rig")))
    for x in [*rng.uniform(-45.0, 0.0, 300), -40.0, -700.0, -800.0, 0.0, 1.5, 710.0]:
        assert c.math("exp", x) == exp_poly(x) == py_exp(x)
    for x in [*rng.uniform(-20.0, 20.0, 300), 0.0, np.pi / 2, -np.pi, 1e5]:
        assert c.math("cos", x) == cos_poly(x) == py_cos(x)
    for y, x in [*zip(rng.normal(0, 5, 300), rng.exponential(2.0, 300)), (0.0, 0.0), (-0.0, 1.0), (1.0, 0.0),
                 (3.0, 1.0), (1.3, 1.0), (0.8, 1.0), (0.5, 1.0)]:
        assert c.math("atan2_right", y, x) == atan2_right(y, x) == py_atan2(y, x)


def _bounded(rows: dict) -> int:
    return sum(not row["diverged"] for row in rows.values())


def test_export_md_sentences_on_sampling_are_the_data() -> None:
    """docs/EXPORT.md: paper_mpso is bounded in 2 of 4 as tuned and 1 of 4 sampled, its nominal run
    diverging at t = 19.92 s; helitune_de is bounded in all four either way. Recomputed here."""
    text = Path(__file__).resolve().parents[2].joinpath("docs", "EXPORT.md").read_text()
    mpso = export_for_preset("paper_mpso").figures
    tuned, sampled = _bounded(mpso["tuned"]), _bounded(mpso["exported"])
    assert f"`paper_mpso` is bounded in {tuned} of the paper's 4 scenarios as tuned and in {sampled} of 4" in text
    assert tuned > sampled  # sampling at 1 kHz loses a scenario
    t_fail = mpso["exported"]["nominal"]["t_end"]
    assert mpso["exported"]["nominal"]["diverged"] and f"diverges at t = {t_fail:.2f} s" in text
    de = export_for_preset("helitune_de").figures
    assert _bounded(de["tuned"]) == _bounded(de["exported"]) == 4
    assert "`helitune_de` stays bounded in all four either way" in text


def test_replay_references_are_the_kernels() -> None:
    """The replay's references (plain Python, so an export compiles nothing) are the kernel's eq. 20
    at every sample of a 20 s run, on both profiles."""
    from heli_core.export.bundle import references
    from heli_core.kernel import reference
    from heli_core.simulate import pack

    for profile in ("paper", "rig"):
        opt = pack("nominal", options_for_profile(profile)).opt
        for k in range(0, 20001, 7):
            assert references(k * 0.001, opt) == reference(k * 0.001, opt)

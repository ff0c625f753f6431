"""Command-line details (issue 14 item 5): --version, the scenarios in `simulate --help`, every
preset in the unknown-preset message, --html to a missing folder refused before simulating,
--compare-pid with a PID preset said to be ignored; and the --html figures: one colour per
controller in every panel, the reference its own style, units on the control panels, a few
thousand points per trace at most."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib.metadata import version

import numpy as np
import pytest

from heli_core.decision import PRESETS, dict_from_vector
from heli_core.options import ModelOptions
from heli_core.pid import PID_PRESETS
from heli_core.plots import MAX_TRACE_POINTS, REFERENCE_LINE, response_figure, thinning_indices
from heli_core.scenarios import SCENARIOS
from heli_core.simulate import simulate


def cli(*args: str, module: str = "heli_core.cli") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("module", ["heli_core.cli", "backend.cli"])
def test_version(module):
    run = cli("--version", module=module)
    assert run.returncode == 0 and run.stdout.strip() == f"helitune {version('helitune')}"


def test_simulate_help_lists_every_scenario_and_the_default():
    text = " ".join(cli("simulate", "--help").stdout.split())
    assert "(default nominal)" in text
    for name, scenario in SCENARIOS.items():
        assert f"{name}: {' '.join(scenario.description.rstrip('.').split())}" in text


def test_an_unknown_preset_lists_every_preset_including_the_pid_ones():
    run = cli("simulate", "--preset", "pid_baselin")
    assert run.returncode == 2 and all(name in run.stderr for name in [*PRESETS, *PID_PRESETS])
    with pytest.raises(ValueError, match="unknown preset 'nope'; valid: .*pid_baseline"):
        simulate("nope")
    with pytest.raises(ValueError, match="'pid_baseline' is a pid preset: use controller 'pid'"):
        simulate("pid_baseline", controller="fuzzy")


def test_html_into_a_missing_folder_fails_before_the_simulation(tmp_path):
    run = cli("simulate", "--html", str(tmp_path / "nope" / "fig.html"))
    assert run.returncode == 2 and run.stderr.startswith("error: html: the folder ") and "does not exist" in run.stderr
    assert "RMSE=" not in run.stdout  # nothing was simulated
    run = cli("simulate", "--html", str(tmp_path))
    assert run.returncode == 2 and "is a folder" in run.stderr


def test_compare_pid_with_a_pid_preset_says_it_is_ignored(tmp_path):
    out = tmp_path / "pid.html"
    run = cli("simulate", "--preset", "pid_baseline", "--option", "t_final=1", "--html", str(out), "--compare-pid")
    assert run.returncode == 0 and "--compare-pid ignored: pid_baseline is itself a PID preset" in run.stderr
    assert "PID baseline (" not in out.read_text()  # no second PID run overlaid
    alone = cli("simulate", "--option", "t_final=1", "--compare-pid")
    assert alone.returncode == 0 and "--compare-pid ignored" in alone.stderr


@pytest.fixture(scope="module")
def figure():
    options = ModelOptions()  # T = 20 s at dt = 1 ms: 20 001 samples a signal
    runs = [simulate("helitune_de", "disturbance", options), simulate("pid_baseline", "disturbance", options, "pid")]
    return runs, response_figure(runs, ["fuzzy", "PID"])


def test_each_controller_keeps_one_colour_and_the_reference_its_own_style(figure):
    _, fig = figure
    runs = [[t for t in fig.data if t.legendgroup == name] for name in ("fuzzy", "PID")]
    assert [len(traces) for traces in runs] == [9, 9]  # outputs, errors, controls x three axes
    colours = [{t.line.color for t in traces} for traces in runs]
    assert all(len(c) == 1 for c in colours) and colours[0] != colours[1]
    references = [t for t in fig.data if t.legendgroup == "reference"]
    assert len(references) == 3
    for ref in references:
        assert (ref.line.color, ref.line.dash, ref.line.width) == (REFERENCE_LINE["color"], REFERENCE_LINE["dash"],
                                                                  REFERENCE_LINE["width"])
    assert not {(t.line.color, t.line.dash) for traces in runs for t in traces} & {("black", "dot")}


def test_the_control_panels_carry_units(figure):
    _, fig = figure
    titles = [a.text for a in fig.layout.annotations]
    assert [t for t in titles if t.startswith(("v1", "v2", "u2"))] == ["v1 (roll) [N]", "v2 (yaw) [N]",
                                                                      "u2 (pitch) [N]"]
    assert all(t.endswith("[rad]") for t in titles[:6])


def test_traces_hold_a_few_thousand_points_and_keep_both_ends(figure, tmp_path):
    runs, fig = figure
    assert len(runs[0].time) == 20001
    assert all(len(t.x) <= MAX_TRACE_POINTS for t in fig.data)
    first = fig.data[0]
    assert first.x[0] == runs[0].time[0] and first.x[-1] == runs[0].time[-1]
    path = tmp_path / "fig.html"
    fig.write_html(path, include_plotlyjs=False)
    assert path.stat().st_size < 2_000_000  # was 12-15 MB with plotly.js; plotly.js itself is about 4.7 MB


@pytest.mark.parametrize("n, most", [(10, 2000), (20001, 2000), (20001, 7), (2001, 2000), (5, 2)])
def test_thinning_keeps_at_most_the_limit_and_both_ends(n, most):
    idx = thinning_indices(n, most)
    assert len(idx) <= most and idx[0] == 0 and idx[-1] == n - 1 and np.all(np.diff(idx) > 0)


def test_a_diverged_simulation_is_not_printed_as_an_rmse(tmp_path):
    diverging = np.full(25, 200.0)
    diverging[3] = diverging[4] = 0.0  # K_p = K_d = 0 (tests/core/test_kernel.py)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(dict_from_vector(diverging)))
    run = cli("simulate", "--params", str(path), "--option", "t_final=1")
    assert run.returncode == 0 and "RMSE=diverged (cost penalty " in run.stdout and "DIVERGED" in run.stdout
    assert not re.search(r"RMSE=\d", run.stdout)

"""Decision vector, options and scenarios: conversions and clear errors for bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from heli_core.decision import (PARAM_NAMES, PRESETS, TABLE4_BOUNDS, WIDE_BOUNDS, ParameterError,
                                dict_from_vector, get_preset, validate_params, vector_from_dict)
from heli_core.options import OPTION_SPECS, ModelOptions, OptionError
from heli_core.pid import DEFAULT_POLES
from heli_core.pid_tuning import tune_pole_frequencies
from heli_core.scenarios import ScenarioError, get_scenario


def test_vector_dict_round_trip_for_every_preset():
    for name in PRESETS:
        vec = get_preset(name)
        assert np.array_equal(vector_from_dict(dict_from_vector(vec)), vec)


def test_table2_mpso_preset_reads_as_printed():
    d = dict_from_vector(get_preset("paper_mpso"))
    assert d["K_eps"] == 83.21 and d["K_d"] == 48.46
    assert [d[f"Gamma_theta_{r}"] for r in ("NL", "NM", "NS", "Z", "PS", "PM", "PL")] == [53, 48, 11, 49, 3, 88, 19]
    assert d["c_de_NL"] == 9.51


def test_bounds_shapes_and_table4():
    assert TABLE4_BOUNDS.shape == WIDE_BOUNDS.shape == (25, 2)
    assert TABLE4_BOUNDS[PARAM_NAMES.index("c_e_NL")].tolist() == [0.0, 10.0]
    assert TABLE4_BOUNDS[PARAM_NAMES.index("K_p")].tolist() == [0.0, 100.0]
    assert np.all(WIDE_BOUNDS == [0.0, 200.0])


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d.pop("K_p"), "K_p"),
    (lambda d: d.update(bogus=1.0), "bogus"),
    (lambda d: d.update(K_eps=float("nan")), "K_eps"),
    (lambda d: d.update(Gamma_theta_Z=-1.0), "Gamma_theta_Z"),
    (lambda d: d.update(c_e_NL=1e9), "c_e_NL"),
    (lambda d: d.update(K_d="ten"), "K_d"),
])
def test_bad_parameter_sets_name_the_field(mutate, field):
    d = dict_from_vector(get_preset("helitune_de"))
    mutate(d)
    with pytest.raises(ParameterError) as err:
        vector_from_dict(d)
    assert err.value.field == field and field in str(err.value)


def test_wrong_length_vector_is_refused():
    with pytest.raises(ParameterError, match="25"):
        validate_params(np.zeros(24))


@pytest.mark.parametrize("data,field", [
    ({"dt": 0.5}, "dt"), ({"dt": float("nan")}, "dt"), ({"k_role": "magic"}, "k_role"),
    ({"roll_limit": "yes"}, "roll_limit"), ({"warp": 1}, "warp"),
    ({"t_final": 120.0, "dt": 1e-5}, "dt"),
])
def test_bad_options_name_the_field(data, field):
    with pytest.raises(OptionError) as err:
        ModelOptions.from_dict(data)
    assert err.value.field == field


def test_every_option_spec_default_is_the_dataclass_default():
    defaults = ModelOptions().to_dict()
    assert {s.name for s in OPTION_SPECS} == set(defaults)
    for spec in OPTION_SPECS:
        assert defaults[spec.name] == spec.default


def test_unknown_scenario():
    with pytest.raises(ScenarioError, match="nominal"):
        get_scenario("moon")


def test_pid_baseline_poles_are_the_grid_optimum_near_them():
    near = {"roll": (0.75, 1.0, 1.5), "yaw": (0.25, 0.5, 0.75), "pitch": (24.0, 32.0)}
    best, _ = tune_pole_frequencies(near)
    assert best == DEFAULT_POLES


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "heli_core.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_cli_simulate_prints_rmse_and_iacs_and_writes_a_figure(tmp_path):
    out = tmp_path / "fig.html"
    run = _cli("simulate", "--preset", "helitune_de", "--scenario", "disturbance", "--option", "t_final=17",
               "--html", str(out), "--compare-pid")
    assert run.returncode == 0, run.stderr
    assert "RMSE=" in run.stdout and "IACS=" in run.stdout
    assert out.stat().st_size > 100_000  # plotly.js is embedded: works offline
    assert "PID baseline" in out.read_text()


@pytest.mark.parametrize("content,field", [
    ({"K_eps": 1.0}, "K_psi"),
    ("extra", "bogus"),
    ("nan", "K_eps"),
    ("bounds", "K_p"),
])
def test_cli_bad_params_file_exits_2_naming_the_field(tmp_path, content, field):
    base = dict_from_vector(get_preset("helitune_de"))
    if content == "extra":
        base["bogus"] = 1.0
        content = base
    elif content == "nan":
        text = json.dumps(base).replace(str(base["K_eps"]), "NaN", 1)
    elif content == "bounds":
        base["K_p"] = -5.0
        content = base
    path = tmp_path / "p.json"
    path.write_text(text if content == "nan" else json.dumps(content))
    run = _cli("simulate", "--params", str(path))
    assert run.returncode == 2
    assert field in run.stderr and "Traceback" not in run.stderr


def test_cli_unknown_preset_and_scenario_exit_2():
    assert _cli("simulate", "--preset", "nope").returncode == 2
    bad = _cli("simulate", "--scenario", "moon")
    assert bad.returncode == 2 and "scenario" in bad.stderr


def test_huge_integer_option_is_an_option_error_not_an_overflow():
    with pytest.raises(OptionError) as err:
        ModelOptions.from_dict({"t_final": 10**400})
    assert err.value.field == "t_final"


@pytest.mark.parametrize("gains,field", [
    ({"Kp_eps": 1.0}, "Ki_eps"),
    ("extra", "bogus"),
    ("negative", "Kd_theta"),
])
def test_bad_pid_gains_name_the_field(gains, field):
    from heli_core.pid import PID_PARAM_NAMES, PID_PRESET
    from heli_core.simulate import resolve_params

    full = dict(zip(PID_PARAM_NAMES, PID_PRESET.tolist()))
    if gains == "extra":
        gains = {**full, "bogus": 1.0}
    elif gains == "negative":
        gains = {**full, "Kd_theta": -1.0}
    with pytest.raises(ParameterError) as err:
        resolve_params(gains, "pid")
    assert err.value.field == field


def test_validation_errors_survive_pickling_to_and_from_worker_processes():
    import pickle

    from heli_core.optimize.base import HyperparameterError
    for exc in (ParameterError("K_p", "must be between 0 and 1000"), OptionError("dt", "too big"),
                ScenarioError("moon"), HyperparameterError("w0", "hyperparameter 'w0' of pso must be ...")):
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)
        assert getattr(back, "field", None) == getattr(exc, "field", None)

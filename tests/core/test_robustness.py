"""The robustness sweep (issue 25, item 6, in part): seeded draws of the rig's uncertain parts,
each within its range, each simulated as drawn; the summary recomputed from the draws; the
`helitune robustness` command, its progress bar, its JSON and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heli_core.cli import main
from heli_core.options import options_for_profile
from heli_core.robustness import Draw, Ranges, RobustnessError, draw_variations, robustness_sweep, run_draw
from heli_core.scenarios import get_scenario
from heli_core.simulate import simulate

SHORT_RIG = options_for_profile("rig_v1", {"t_final": 2.0})


def test_draws_are_seeded_and_within_their_ranges():
    first, again, other = draw_variations(50, 7), draw_variations(50, 7), draw_variations(50, 8)
    assert first == again and first != other
    ranges = Ranges()
    for d in first:
        assert ranges.mass_scale[0] <= d.mass_scale <= ranges.mass_scale[1]
        assert ranges.rotor_gain[0] <= d.rotor_gain_front <= ranges.rotor_gain[1]
        assert ranges.rotor_gain[0] <= d.rotor_gain_back <= ranges.rotor_gain[1]
        assert ranges.reverse_thrust_factor[0] <= d.reverse_thrust_factor <= ranges.reverse_thrust_factor[1]
        assert ranges.motor_time_constant[0] <= d.motor_time_constant <= ranges.motor_time_constant[1]
        assert ranges.measurement_noise[0] <= d.measurement_noise <= ranges.measurement_noise[1]
    assert 10 < sum(d.encoders for d in first) < 40  # about half
    assert len({d.rotor_gain_front - d.rotor_gain_back for d in first}) == 50  # the two rotors drawn apart


def test_a_draw_is_the_simulation_of_its_options_and_its_scaled_mass():
    draw = draw_variations(1, 3)[0]
    done = run_draw("pid_rig_v1", draw, SHORT_RIG, "mass_1_5", controller="pid")
    options = draw.options(SHORT_RIG)
    assert (options.rotor_gain_front, options.motor_time_constant) == (draw.rotor_gain_front, draw.motor_time_constant)
    assert options.sensing == ("encoders" if draw.encoders else "exact")
    scen = get_scenario("mass_1_5")
    from heli_core.scenarios import Scenario

    same = simulate("pid_rig_v1", Scenario("x", "", "", mass_scale=1.5 * draw.mass_scale), options, controller="pid")
    assert done.rmse == same.rmse and done.bounded == (not same.diverged) and scen.mass_scale == 1.5
    forces = same.series["F_f_rotor"], same.series["F_b_rotor"]
    assert done.force_variation == pytest.approx(sum(np.abs(np.diff(f)).sum() for f in forces) / same.t_end)


def test_the_summary_is_the_draws():
    seen = []
    sweep = robustness_sweep("pid_rig_v1", SHORT_RIG, draws=6, seed=1, controller="pid",
                             progress=lambda done, total: seen.append((done, total)))
    assert seen == [(i, 6) for i in range(1, 7)]
    assert sweep.bounded_fraction == sum(d.bounded for d in sweep.draws) / 6
    bounded = [d.rmse for d in sweep.draws if d.bounded]
    assert sweep.quantiles["p50"] == pytest.approx(float(np.median(bounded)))
    assert sweep.to_dict()["draws"][0]["index"] == 0


def test_a_sweep_without_variation_is_the_plain_run():
    fixed = Ranges(mass_scale=(1.0, 1.0), rotor_gain=(1.0, 1.0), reverse_thrust_factor=(1.0, 1.0),
                   motor_time_constant=(0.0, 0.0), encoders=0.0, measurement_noise=(0.0, 0.0))
    sweep = robustness_sweep("pid_rig_v1", SHORT_RIG, draws=2, seed=0, controller="pid", ranges=fixed)
    plain = simulate("pid_rig_v1", "nominal", SHORT_RIG, controller="pid")
    assert all(d.rmse == plain.rmse for d in sweep.draws)


@pytest.mark.parametrize("kwargs, field", [({"draws": 0}, "draws"), ({"seed": -1}, "seed"),
                                           ({"ranges": Ranges(mass_scale=(1.2, 0.8))}, "mass_scale"),
                                           ({"ranges": Ranges(encoders=1.5)}, "encoders")])
def test_bad_settings_name_their_field(kwargs, field):
    with pytest.raises(RobustnessError) as err:
        robustness_sweep("pid_rig_v1", SHORT_RIG, **({"draws": 1} | kwargs))
    assert err.value.field == field


def test_the_command_prints_the_summary_writes_the_draws_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "sweep.json"
    assert main(["robustness", "--preset", "pid_rig_v1", "--draws", "4", "--seed", "2", "--option", "t_final=2",
                 "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "bounded" in captured.out and "4 draws (seed 2)" in captured.out and "[" in captured.err  # the bar
    data = json.loads(out.read_text())
    assert len(data["draws"]) == 4 and 0.0 <= data["bounded_fraction"] <= 1.0
    assert [Draw(**{k: v for k, v in d.items()}).index for d in data["draws"]] == [0, 1, 2, 3]
    assert main(["robustness", "--preset", "pid_rig_v1", "--draws", "0", "--quiet"]) == 2
    assert "draws: must be an integer from 1" in capsys.readouterr().err
    assert main(["robustness", "--preset", "nope", "--quiet"]) == 2
    assert "preset: unknown preset" in capsys.readouterr().err


RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "robustness"


@pytest.mark.parametrize("preset, controller", [("rig_v1_mpso", "fuzzy"), ("pid_rig_v1", "pid")])
def test_the_published_sweeps_are_what_the_sweep_gives_and_fall_short_of_rig_v2s_95_percent(preset, controller):
    """docs/MODEL.md, "Robustness sweep": today's rig controllers on 200 draws, recomputed."""
    stored = json.loads((RESULTS / f"{preset}-nominal-200-seed0.json").read_text())
    sweep = robustness_sweep(preset, options_for_profile("rig_v1"), draws=200, seed=0, controller=controller)
    assert sweep.to_dict() == stored
    assert sweep.bounded_fraction < 0.95  # the published rig controllers are not robust to these parts yet

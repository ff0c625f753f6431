"""The verdict on a study's bests: which pass the publication rule, and which one replaces the
profile's preset (docs/MODEL.md, "Publishing a study's best"). The published study reaches one
branch (tests/core/test_published.py checks it on the data); these rows reach every branch."""

from __future__ import annotations

from heli_core.campaign.comparison import Contender, publication_sentence, sweep_no_worse


def _sweep(bounded: int, median: float) -> dict:
    return {"draws": 200, "bounded": bounded, "median_rmse": median, "median_variation": 1.0, "mean_saturated": 0.1}


def _row(name: str, cost: float, sweep: dict | None, publishable: bool, preset_cost: float, preset_sweep: dict | None):
    beats = cost < preset_cost
    no_worse = sweep_no_worse(sweep, preset_sweep)
    return {"contender": Contender(name, name, "fuzzy", (0.0,), "test"), "cost": cost, "sweep": sweep,
            "publishable": publishable, "beats_preset": beats, "sweep_no_worse": no_worse,
            "replaces_preset": publishable and beats and no_worse}


def _pub(rows_spec, preset_cost=0.45, preset_sweep=_sweep(198, 0.61)):
    rows = [_row(*spec, preset_cost, preset_sweep) for spec in rows_spec]
    return {"preset": "rig_x", "preset_cost": preset_cost, "preset_sweep": preset_sweep, "tolerance": 1e-3,
            "rows": rows}


def test_a_sweep_is_no_worse_only_with_as_many_bounded_draws_and_no_higher_median():
    preset = _sweep(198, 0.61)
    assert sweep_no_worse(_sweep(198, 0.61), preset)
    assert sweep_no_worse(_sweep(200, 0.50), preset)
    assert not sweep_no_worse(_sweep(197, 0.50), preset)  # one draw more lost
    assert not sweep_no_worse(_sweep(200, 0.62), preset)  # worse tracking over the bounded draws
    assert not sweep_no_worse(None, preset) and not sweep_no_worse(_sweep(200, 0.5), None)


def test_the_lowest_j_among_the_bests_with_a_sweep_no_worse_replaces_the_preset():
    line = publication_sentence(_pub([("A", 0.40, _sweep(199, 0.60), True),   # lower J, better sweep
                                      ("B", 0.30, _sweep(190, 0.70), True),   # lowest J, weaker sweep
                                      ("C", 0.35, _sweep(200, 0.55), True)]))  # lower J, better sweep
    assert "**C passes, its J (0.3500) is below `rig_x`'s (0.4500)" in line
    assert "it replaces the preset" in line and "the preset stays" not in line
    assert "198 of 200 draws bounded, median RMSE 0.6100" in line


def test_a_lower_j_with_a_weaker_sweep_keeps_the_preset_and_names_the_trade():
    line = publication_sentence(_pub([("B", 0.30, _sweep(190, 0.70), True), ("D", 0.40, _sweep(198, 0.62), True),
                                      ("E", 0.20, _sweep(200, 0.40), False)]))  # not publishable: never counted
    assert "the preset stays" in line and "replaces" not in line
    assert line.count("has a lower J") == 2
    assert line.index("B has a lower J (0.3000)") < line.index("D has a lower J (0.4000)")  # lowest J first
    assert "**Publishable: 2 of the 3 bests** (B, D)" in line and "E has" not in line


def test_no_passing_best_below_the_presets_j_keeps_the_preset():
    line = publication_sentence(_pub([("F", 0.50, _sweep(200, 0.40), True), ("G", 0.10, _sweep(150, 0.3), False)]))
    assert "**none that passes has a J below `rig_x`'s (0.4500)**: the preset stays." in line


def test_a_preset_without_a_recorded_sweep_is_not_replaced_blindly():
    line = publication_sentence(_pub([("A", 0.40, _sweep(200, 0.50), True)], preset_sweep=None))
    assert "`rig_x`'s sweep is not recorded" in line and "the preset stays until it is" in line

"""Model profiles, cost options and the rotor forces in the dashboard (headless Chromium, real backend).

The profile selector fills the model options and changes the run; the rotor panel draws the
profile's limits; a run that asks more of the rotors than the rig's give says so beside its
RMSE; the job form sends the profile and the cost options, and the job runs with them.
"""

from __future__ import annotations

import pytest

from dashboard_support import SHORT, open_dashboard, screenshot, wait_job

pytestmark = pytest.mark.browser


def js_fmt3(x: float) -> str:
    """The dashboard's fmt(x, 3) (Number(x.toPrecision(3)).toString()) for 1e-3 <= |x| < 1e6."""
    v = float(f"{x:.3g}")
    return str(int(v)) if v.is_integer() else repr(v)


def draws(page) -> int:
    return page.evaluate("window.__heliTiming.draws")


def wait_redraw(page, before: int) -> None:
    page.wait_for_function(f"() => window.__heliTiming.draws > {before} && !document.querySelector('#tune-plot[aria-busy]')")


def settle(page) -> None:
    """Wait until no simulation is in flight or queued, so the plot shows the latest inputs."""
    idle = "() => { const t = window.__heli.modules.tune; return !t.inFlight && !t.dirty && !t.settlePending; }"
    page.wait_for_function(idle)
    page.wait_for_timeout(100)
    page.wait_for_function(idle)


def rig(api) -> dict:
    return next(p for p in api.get("api/profiles").json() if p["options"].get("rotor_limits"))


def exceeding_paper_preset(api) -> tuple[dict, dict]:
    """A fuzzy preset made for the paper model whose demanded thrust exceeds the rig's rotors."""
    limit = rig(api)["options"]["rotor_thrust_max"]
    for preset in api.get("api/presets").json()["fuzzy"]:
        if preset["profile"] != "paper":
            continue
        run = api.post("api/simulate", json={"preset": preset["name"], "profile": "paper", "points": 10}).json()
        if run["actuators"]["peak_demand"] > limit:
            return preset, run
    pytest.skip("no paper preset asks more than the rig's rotors give")


def tune_on(page, preset_name: str) -> None:
    open_dashboard(page, "tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    page.select_option("#t-preset", preset_name)
    before = draws(page)
    page.click("#t-load-preset")
    wait_redraw(page, before)
    settle(page)


def test_the_profile_selector_fills_the_options_and_changes_the_run(page, api):
    preset, _ = exceeding_paper_preset(api)
    tune_on(page, preset["name"])
    assert page.input_value("#t-profile") == "paper"
    paper_rmse = page.inner_text("#metrics tr[data-source=a] .metric-rmse")
    paper_y = page.evaluate("document.querySelector('#tune-plot').data[3].y.slice(0, 400)")
    rig_profile = rig(api)
    before = draws(page)
    page.select_option("#t-profile", rig_profile["name"])
    wait_redraw(page, before)
    settle(page)
    # the form shows the profile's values, and only the profile's name is sent (no overrides)
    assert page.is_checked("#tune-opt-rotor_limits")
    for name, value in rig_profile["options"].items():
        if isinstance(value, bool):
            assert page.is_checked(f"#tune-opt-{name}") is value, name
        elif isinstance(value, str):
            assert page.input_value(f"#tune-opt-{name}") == value, name
        else:
            assert float(page.input_value(f"#tune-opt-{name}")) == pytest.approx(value), name
    ctx = page.evaluate("window.__heli.modules.tune.context()")
    assert ctx["profile"] == rig_profile["name"] and ctx["options"] == {}
    assert "profile rig" in page.inner_text("#tune-options-summary")
    want = api.post("api/simulate", json={"params": page.evaluate("window.__heli.modules.tune.params"),
                                          "profile": rig_profile["name"], "points": 10}).json()
    rmse = page.inner_text("#metrics tr[data-source=a] .metric-rmse")
    assert rmse != paper_rmse and float(rmse) == pytest.approx(want["rmse"], rel=1e-4)
    assert page.evaluate("document.querySelector('#tune-plot').data[3].y.slice(0, 400)") != paper_y
    # an individual option overrides the profile
    page.click("#tune-options-details > summary")
    before = draws(page)
    page.uncheck("#tune-opt-rotor_limits")
    wait_redraw(page, before)
    settle(page)
    assert page.evaluate("window.__heli.modules.tune.context()")["options"] == {"rotor_limits": False}
    assert page.get_attribute("#tune-rotors", "data-limits") == ""
    # choosing a preset switches to the preset's own profile
    before = draws(page)
    page.click("#t-load-preset")
    wait_redraw(page, before)
    assert page.input_value("#t-profile") == preset["profile"]


def test_the_rotor_panel_draws_the_rig_limits_and_a_demand_beyond_them_is_named(page, api):
    preset, paper_run = exceeding_paper_preset(api)
    rig_profile = rig(api)
    limit = rig_profile["options"]["rotor_thrust_max"]
    tune_on(page, preset["name"])
    note = page.inner_text("#metrics tr[data-source=a] .metric-rotors")
    assert note.strip() == (f"needs {js_fmt3(paper_run['actuators']['peak_demand'])} N; the {rig_profile['label']}'s "
                    f"rotors give {js_fmt3(limit)} N")
    assert page.get_attribute("#metrics tr[data-source=a] .metric-rotors", "data-exceeds") == "true"
    figure = page.evaluate("() => { const gd = document.querySelector('#tune-rotors');"
                           " return {names: gd.data.map(t => t.name), shapes: gd.layout.shapes || []}; }")
    assert figure["names"] == ["demanded", "applied", "demanded", "applied"] and figure["shapes"] == []
    before = draws(page)
    page.select_option("#t-profile", rig_profile["name"])
    wait_redraw(page, before)
    settle(page)
    figure = page.evaluate("""() => { const gd = document.querySelector('#tune-rotors');
        return {shapes: gd.layout.shapes.map(s => [s.yref, s.y0, s.y1]),
                applied: [gd.data[1].y, gd.data[3].y], demanded: [gd.data[0].y, gd.data[2].y]}; }""")
    low, high = rig_profile["options"]["rotor_thrust_min"], rig_profile["options"]["rotor_thrust_max"]
    assert sorted(figure["shapes"]) == sorted([["y", low, low], ["y", high, high], ["y2", low, low],
                                               ["y2", high, high]])
    assert all(abs(v) <= limit + 1e-12 for series in figure["applied"] for v in series if v is not None)
    assert max(abs(v) for series in figure["demanded"] for v in series if v is not None) > limit
    note = page.inner_text("#metrics tr[data-source=a] .metric-rotors")
    assert note.strip().startswith("needs ") and "held at the limit" in note
    screenshot(page, "tune-rig-rotors")


def test_the_job_form_sends_the_profile_and_the_cost_options(page, api, console):
    console.allow(r"status of 422")
    open_dashboard(page)
    rig_profile = rig(api)
    # the cost fields are the service's: one input per GET /api/cost-fields in both forms
    fields = api.get("api/cost-fields").json()
    for field in fields:
        dashed = field["name"].replace("_", "-")
        for form in ("#job-form", "#campaign-form"):
            prefix = "f" if form == "#job-form" else "cf"
            assert page.locator(f"{form} #{prefix}-{dashed}[name={field['name']}]").count() == 1, (form, field)
    assert page.is_disabled("#f-step-tolerance")  # needs the step check
    page.select_option("#f-profile", rig_profile["name"])
    assert page.is_checked("#job-opt-rotor_limits")
    assert page.is_disabled("#f-robust-aggregate")
    page.check("#f-robust")
    page.select_option("#f-robust-aggregate", "worst")
    page.fill("#f-effort-weight", "1001")
    page.fill("#f-iterations", "3")
    page.fill("#f-population", "6")
    page.fill("#f-seed", "4")
    page.click("#job-options-details > summary")
    page.fill("#job-opt-t_final", str(SHORT["t_final"]))
    page.click("#start-job")
    page.wait_for_selector("#job-form-errors:not([hidden])")
    assert "1000" in page.inner_text("#err-effort_weight")
    assert page.inner_text("#f-cost-summary").startswith("Cost: fix the effort weight")  # not asked: it would 422
    page.fill("#f-effort-weight", "0.5")
    page.check("#f-step-check")
    page.fill("#f-step-tolerance", "0.05")
    # the form shows the service's own sentence (POST /api/cost), the one the job will carry
    expected = api.post("api/cost", params={"profile": rig_profile["name"]},
                        json={"scenario": "nominal", "robust": True, "robust_aggregate": "worst", "effort_weight": 0.5,
                              "step_check": True, "step_tolerance": 0.05}).json()["description"]
    rig_cases = ", ".join(rig_profile["scenarios"])
    assert f"worst over {rig_cases}" in expected and "differ by more than 0.05" in expected
    page.wait_for_function("(text) => document.querySelector('#f-cost-summary').textContent === text",
                           arg=f"Cost: {expected}.")
    page.click("#start-job")
    job_id = int(page.wait_for_function(
        "() => (/Job #(\\d+) submitted/.exec(document.querySelector('#job-form-status').textContent) || [])[1]"
    ).json_value())
    job = wait_job(api, job_id, timeout=120)
    assert job["status"] == "completed", job
    request = job["request"]
    cost = request["cost"]
    assert (request["profile"], cost["effort_weight"], cost["robust_aggregate"], cost["step_check"],
            cost["step_tolerance"]) == (rig_profile["name"], 0.5, "worst", True, 0.05)
    assert request["options"]["rotor_limits"] is True and request["options"]["t_final"] == SHORT["t_final"]
    page.wait_for_selector(f"#job-row-{job_id}[data-status=completed]")
    assert job["cost"] in page.inner_text(f"#job-row-{job_id} .job-cost")
    assert job["cost"] == expected  # what the form said before the job existed


def test_the_scenario_list_puts_the_profiles_own_first_and_says_their_magnitudes(page, api):
    open_dashboard(page, "tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    groups = "Array.from(document.querySelectorAll('#t-scenario optgroup')).map((g) => " \
             "[g.label, Array.from(g.querySelectorAll('option')).map((o) => o.value)])"
    for profile in api.get("api/profiles").json():
        page.select_option("#t-profile", profile["name"])
        own, *rest = page.evaluate(groups)
        assert own == [f"{profile['label']} scenarios", profile["scenarios"]]
        listed = own[1] + [name for _, names in rest for name in names]
        assert sorted(listed) == sorted(s["name"] for s in api.get("api/scenarios").json())
    page.select_option("#t-profile", "rig")
    page.select_option("#t-scenario", "disturbance_rig")
    rig_steps = next(s for s in api.get("api/scenarios", params={"profile": "rig"}).json()
                     if s["name"] == "disturbance_rig")["disturbances"]
    about = page.inner_text("#t-scenario-about")
    assert all(f"{d['magnitude']:.3f}" in about for d in rig_steps) and "N m" in about
    page.select_option("#t-profile", "paper")  # the chosen scenario stays chosen under another profile
    assert page.input_value("#t-scenario") == "disturbance_rig"
    page.select_option("#t-scenario", "mass_1_5")
    assert "x1.5" in page.inner_text("#t-scenario-about")

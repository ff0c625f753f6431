"""ViewerService: lifecycle and port, scene graph after a load, poses at playback time, clients."""

from __future__ import annotations

import multiprocessing
import socket
import time

import numpy as np
import pytest
import viser.transforms as tf

from backend.viewer import ViewerError, ViewerService
from backend.viewer.probe import ViserProbe
from heli_core.options import ModelOptions, options_for_profile
from heli_core.simulate import simulate

MOVING = ("heli/travel", "heli/travel/elevation", "heli/travel/elevation/pitch",
          "ghost/travel", "ghost/travel/elevation", "ghost/travel/elevation/pitch")
EXPECTED = {
    "", "/base", "/post", "/label", "/heli", "/heli/travel", "/heli/travel/hub",
    "/heli/travel/elevation", "/heli/travel/elevation/arm", "/heli/travel/elevation/counterweight",
    "/heli/travel/elevation/pitch", "/heli/travel/elevation/pitch/body",
    "/heli/travel/elevation/pitch/front", "/heli/travel/elevation/pitch/front/motor",
    "/heli/travel/elevation/pitch/front/disc", "/heli/travel/elevation/pitch/front/rotor",
    "/heli/travel/elevation/pitch/front/rotor/blade",
    "/heli/travel/elevation/pitch/back", "/heli/travel/elevation/pitch/back/motor",
    "/heli/travel/elevation/pitch/back/disc", "/heli/travel/elevation/pitch/back/rotor",
    "/heli/travel/elevation/pitch/back/rotor/blade",
    "/ghost", "/ghost/travel", "/ghost/travel/elevation", "/ghost/travel/elevation/arm",
    "/ghost/travel/elevation/counterweight", "/ghost/travel/elevation/pitch",
    "/ghost/travel/elevation/pitch/body", "/ghost/travel/elevation/pitch/front",
    "/ghost/travel/elevation/pitch/front/disc", "/ghost/travel/elevation/pitch/back",
    "/ghost/travel/elevation/pitch/back/disc",
}


def bindable(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is fine, a listener is not
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
            return True
        except OSError:
            return False


def expected_poses(res, t: float) -> dict[str, np.ndarray]:
    """SO3 of the simulated angles at the sample nearest to t (the test's own computation)."""
    i = int(np.argmin(np.abs(res.time - t)))
    s = {k: v[i] for k, v in res.series.items()}
    return {
        "heli/travel": tf.SO3.from_z_radians(s["psi"]).wxyz,
        "heli/travel/elevation": tf.SO3.from_y_radians(-s["eps"]).wxyz,
        "heli/travel/elevation/pitch": tf.SO3.from_x_radians(s["theta"]).wxyz,
        "ghost/travel": tf.SO3.from_z_radians(s["psi_d"]).wxyz,
        "ghost/travel/elevation": tf.SO3.from_y_radians(-s["eps_d"]).wxyz,
        "ghost/travel/elevation/pitch": tf.SO3.from_x_radians(s["theta_d"]).wxyz,
    }


def test_starts_on_the_requested_port_and_stop_frees_it(free_port):
    port = free_port()
    svc = ViewerService(port=port).start()
    try:
        assert svc.port == port and svc.url == f"http://127.0.0.1:{port}"
        assert not bindable(port)
        assert svc.status()["running"] is True
    finally:
        svc.stop()
    assert bindable(port)
    assert svc.status()["running"] is False and svc.port == port
    svc.stop()  # idempotent


def test_a_busy_port_is_skipped_and_the_real_port_read_back(free_port):
    port = free_port()
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", port))
        busy.listen()
        with ViewerService(port=port) as svc:
            assert svc.port is not None and svc.port != port
            assert svc.url.endswith(f":{svc.port}")
            probe = ViserProbe(svc.url, svc.upstream_headers)  # the page is really served there
            try:
                assert probe.wait_for(lambda p: p.windows > 0)
            finally:
                probe.close()


def _start_in_pool_worker(port: int) -> str:
    try:
        ViewerService(port=port).start().stop()
    except ViewerError as exc:
        return str(exc)
    return "started"


def test_refuses_to_start_inside_a_worker_process(free_port):
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert "service process" in pool.apply(_start_in_pool_worker, (free_port(),))


def test_load_two_helicopters_builds_the_expected_scene(service, sims):
    info = service.load(sims["fuzzy"], sims["pid"], autoplay=False)
    assert info["duration"] == pytest.approx(sims["fuzzy"].time[-1])
    assert [h["prefix"] for h in info["helicopters"]] == ["/a", "/b"]
    names = set(service.node_names())
    assert names == {p + n for p in ("/a", "/b") for n in EXPECTED}
    scene_nodes = set(service.server.scene._handle_from_node_name)
    assert names <= scene_nodes and "/floor" in scene_nodes
    # side by side, not on top of each other
    assert np.linalg.norm(service.node("/a").position - service.node("/b").position) >= 1.5
    # a second load with one run removes /b
    service.load(sims["pid"], autoplay=False)
    assert set(service.node_names()) == {"/a" + n for n in EXPECTED}
    assert not any(n.startswith("/b") for n in service.server.scene._handle_from_node_name)


@pytest.mark.parametrize("t", [0.0, 0.4567, 1.5, 3.2, 6.0, 99.0])
def test_frames_at_playback_time_equal_the_simulated_angles(service, sims, t):
    a, b = sims["fuzzy"], sims["pid"]
    service.load(a, b, autoplay=False)
    service.seek(t)
    for prefix, res in (("/a", a), ("/b", b)):
        for name, q in expected_poses(res, min(t, res.time[-1])).items():
            assert np.allclose(service.node(f"{prefix}/{name}").wxyz, q, atol=1e-7), (prefix, name, t)


def test_rotors_spin_with_their_thrust(service, sims):
    res = sims["fuzzy"]
    service.load(res, autoplay=False)
    t = 2.0
    service.seek(t)
    i = int(np.argmin(np.abs(res.time - t)))
    from backend.viewer.model import spin_angle
    front = spin_angle(res.time, res.series["F_f"])[i]
    back = -spin_angle(res.time, res.series["F_b"])[i]
    assert np.allclose(service.node("/a/heli/travel/elevation/pitch/front/rotor").wxyz,
                       tf.SO3.from_z_radians(front).wxyz, atol=1e-7)
    assert np.allclose(service.node("/a/heli/travel/elevation/pitch/back/rotor").wxyz,
                       tf.SO3.from_z_radians(back).wxyz, atol=1e-7)


def test_clients_receive_the_animation_and_a_reconnecting_one_gets_the_current_scene(service, sims):
    a, b = sims["fuzzy"], sims["pid"]
    service.load(a, b, autoplay=False)
    first, second = (ViserProbe(service.url, service.upstream_headers) for _ in range(2))
    try:
        assert first.wait_for(lambda p: len(service.server.get_clients()) == 2)
        assert service.status()["clients"] == 2
        service.seek(2.5)
        want = expected_poses(a, 2.5)["heli/travel/elevation"]
        for probe in (first, second):
            assert probe.wait_for(lambda p: np.allclose(
                p.orientations.get("/a/heli/travel/elevation", (9,) * 4), want, atol=1e-6))
        # both see frames while playing
        before = [p.snapshot()["pose_windows"] for p in (first, second)]
        service.play()
        time.sleep(0.5)
        service.pause()
        after = [p.snapshot()["pose_windows"] for p in (first, second)]
        assert all(y - x >= 5 for x, y in zip(before, after))
    finally:
        first.close()
        second.close()
    # a client that connects now (a reload) gets the current scene and poses
    service.seek(4.0)
    again = ViserProbe(service.url, service.upstream_headers)
    try:
        want = expected_poses(b, 4.0)
        assert again.wait_for(lambda p: set(service.node_names()) <= p.nodes
                              and np.allclose(p.orientations.get("/b/heli/travel", (9,) * 4),
                                              want["heli/travel"], atol=1e-6))
    finally:
        again.close()


def test_playback_speed_loop_and_end(free_port):
    run = simulate("pid_baseline", controller="pid", options=ModelOptions(t_final=1.0))
    with ViewerService(port=free_port(), fps=60.0) as svc:
        svc.load(run, autoplay=False)
        svc.set_speed(4.0)
        svc.set_loop(False)
        assert svc.status()["speed"] == 4.0 and svc.status()["loop"] is False
        start = time.perf_counter()
        svc.play()
        while svc.playing and time.perf_counter() - start < 3.0:
            time.sleep(0.01)
        elapsed = time.perf_counter() - start
        assert not svc.playing and svc.t == pytest.approx(1.0)
        assert 0.15 < elapsed < 1.0  # 1 s of simulation at 4x: 0.25 s of wall time
        svc.set_loop(True)
        svc.set_speed(2.0)
        svc.play()  # from the end: restarts at 0, then wraps around
        time.sleep(0.8)
        assert svc.playing and 0.0 <= svc.t < 1.0
        svc.pause()
        t = svc.t
        time.sleep(0.2)
        assert svc.t == t  # paused
        with pytest.raises(ValueError):
            svc.set_speed(8.0)


def test_disturbance_markers_slider_marks_and_readout(service, sims):
    res = sims["disturbance"]
    service.load(res, autoplay=False)
    roll = service.node("/a/disturbance/roll")
    pitch = service.node("/a/disturbance/pitch")
    assert "/a/disturbance/yaw" not in service.node_names()  # starts at 16 s, after this 14.5 s run
    service.seek(11.9)
    assert not roll.visible and not pitch.visible
    assert "disturbance:" not in service._gui["readout"].content
    service.seek(12.5)
    assert roll.visible and not pitch.visible
    readout = service._gui["readout"].content
    assert "t = 12.50 s" in readout and "roll (since 12 s)" in readout
    marks = service._gui["time"]._marks
    assert [(m.value, m.label) for m in marks] == [(0.0, "0"), (12.0, "roll"), (14.0, "pitch"),
                                                   (14.5, "14.5")]
    i = int(np.argmin(np.abs(res.time - 12.5)))
    assert f"{np.degrees(res.series['e_eps'][i]):+7.1f}°" in readout


def test_status_and_errors(sims, free_port):
    svc = ViewerService(port=free_port())
    assert svc.status()["running"] is False and svc.url is None
    with pytest.raises(ViewerError):
        svc.load(sims["pid"])
    with svc:
        svc.load(sims["pid"], sims["fuzzy"], titles=["PID baseline", "MPSO best"])
        st = svc.status()
        assert st["loaded"] and st["playing"] and st["duration"] == pytest.approx(6.0)
        assert [h["title"] for h in st["helicopters"]] == ["PID baseline", "MPSO best"]
        assert st["clients"] == 0 and st["url"] == svc.url
    with pytest.raises(ValueError):
        ViewerService(port=1, fps=0.0)


def test_no_share_tunnel(service):
    assert service.server.request_share_url() is None  # never reaches out to a share server


def front_row(service) -> str:
    return next(row for row in service._readout_markdown().splitlines() if row.startswith("| front"))


def test_a_rotor_disc_turns_red_while_its_thrust_is_held_at_the_limit(service):
    from backend.viewer.scene import DISC_COLOR, SATURATED_COLOR

    res = simulate("paper_mpso", options=options_for_profile("rig", {"t_final": 4.0}))
    limit = res.options.rotor_thrust_max
    clipped = np.abs(res.series["F_f_demand"]) > limit + 1e-6  # the test's own reading of the run
    free = np.abs(res.series["F_f_demand"]) < limit - 1e-6
    assert clipped.any() and free.any(), "the run must both saturate and not"
    t_clipped, t_free = res.time[np.argmax(clipped)], res.time[np.argmax(free)]
    service.load(res, autoplay=False)
    disc = "/a/heli/travel/elevation/pitch/front/disc"
    probe = ViserProbe(service.url, service.upstream_headers)
    try:
        service.seek(float(t_clipped))
        assert tuple(service.node(disc).color) == SATURATED_COLOR
        assert probe.wait_for(lambda p: p.colors.get(disc) == SATURATED_COLOR)  # what a browser is sent
        assert "needs" in front_row(service)
        service.seek(float(t_free))
        assert tuple(service.node(disc).color) == DISC_COLOR
        assert probe.wait_for(lambda p: p.colors.get(disc) == DISC_COLOR)
        assert "needs" not in front_row(service)
    finally:
        probe.close()
    assert service.status()["helicopters"][0]["actuators"] == res.actuators.to_dict()


def test_without_rotor_limits_no_disc_is_ever_red(service, sims):
    from backend.viewer.model import trajectory

    traj = trajectory(sims["fuzzy"].time, sims["fuzzy"].series)
    assert not traj.saturated_front.any() and not traj.saturated_back.any()

"""Projection onto the race line and the reference window, on analytic geometry."""

import numpy as np
import pytest

from asnmpc.track.library import TrackLibrary
from asnmpc.track.projection import Projector
from asnmpc.track.reference import Planner


@pytest.fixture
def circle(ggv, tmp_path):
    return TrackLibrary(tmp_path).load("circle", ggv)


@pytest.fixture
def oval(ggv, tmp_path):
    return TrackLibrary(tmp_path).load("oval", ggv)


def test_the_compiled_search_is_the_numpy_search_bit_for_bit(oval, tmp_path):
    """Random walks near and far from the line, searches over the start line and NaN positions: the C search
    (``projection.c``) gives the numpy search's projection, field for field, exactly."""
    from asnmpc.native import NativeBuild

    fast, slow = Projector(oval, native=NativeBuild(tmp_path)), Projector(oval)
    assert fast.mode == "compiled" and slow.mode == "interpreted"
    rng = np.random.default_rng(7)
    n = len(oval.x)
    for walk in range(6):
        i = int(rng.integers(n))
        for step in range(300):
            i = (i + int(rng.integers(-3, 6))) % n  # forward mostly, across the start line too
            px, py = oval.x[i] + rng.normal(0, [0.5, 5.0, 40.0][walk % 3]), oval.y[i] + rng.normal(0, 2.0)
            if step == 150 and walk == 5:
                px = np.nan
            got, want = fast.project(px, py), slow.project(px, py)
            assert got == want or (np.isnan(want.s) and got.index == want.index), (walk, step, got, want)
        fast.reset(), slow.reset()


def test_e_lat_on_circle_is_radial_distance(circle):
    """Counter-clockwise circle of R = 100 about (0, 100): left (inside) is positive, to the chord
    polyline (not the vertices), so the error is below the sagitta of a 1 m chord."""
    proj = Projector(circle)
    rng = np.random.default_rng(1)
    for _ in range(200):
        phi = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(95, 105)
        p = proj.project(r * np.sin(phi), 100 - r * np.cos(phi))
        proj.reset()
        assert p.e_lat == pytest.approx(100 - r, abs=2e-3)


def test_e_lat_on_oval_straight_and_between_vertices(oval):
    proj = Projector(oval)
    p = proj.project(150.37, -2.5)  # bottom straight runs along +x at y=0: right of it is negative
    assert p.e_lat == pytest.approx(-2.5, abs=1e-9)
    assert p.s == pytest.approx(150.37, abs=1e-6)


def test_local_search_follows_across_the_lap_wrap(circle):
    proj = Projector(circle)
    L = circle.length
    s_seen = []
    for s in np.linspace(L - 30, L + 30, 61):
        phi = s / 100.0
        s_seen.append(proj.project(100 * np.sin(phi), 100 - 100 * np.cos(phi)).s)
    unwrapped = np.unwrap(np.array(s_seen) * 2 * np.pi / L) * L / (2 * np.pi)
    assert np.all(np.diff(unwrapped) > 0.9)


def test_local_search_finds_what_a_search_of_the_whole_lap_finds(oval):
    """Along two laps with lateral offsets up to 3 m, the search around the last foot point (a slice of the
    line, or indices wrapped over the start line) gives the foot point of a search over every segment."""
    local, whole = Projector(oval), Projector(oval)
    nx, ny = oval.normals()
    rng = np.random.default_rng(2)
    for s in np.arange(0.0, 2 * oval.length, 0.7):
        i = int(np.searchsorted(oval.s, s % oval.length, side="right")) - 1
        off = rng.uniform(-3, 3)
        px, py = float(oval.at("x", s)) + off * nx[i], float(oval.at("y", s)) + off * ny[i]
        whole.reset()
        a, b = local.project(px, py), whole.project(px, py)
        assert (a.s, a.e_lat, a.index) == (b.s, b.e_lat, b.index)


def test_the_foot_points_segment_gives_the_fields_at_its_arc_length(oval):
    """A projection's segment and its distance along it locate its arc length, and ``fields_on_segment`` there
    gives ``fields_at`` of that arc length (to rounding: the one takes s - s_i as the distance, the other the distance)."""
    proj = Projector(oval)
    nx, ny = oval.normals()
    rng = np.random.default_rng(3)
    names = ("w_left", "w_right", "x", "v_ref")
    for s in rng.uniform(0.0, oval.length, 300):
        i = int(np.searchsorted(oval.s, s, side="right")) - 1
        off = rng.uniform(-4, 4)
        p = proj.project(float(oval.at("x", s)) + off * nx[i], float(oval.at("y", s)) + off * ny[i])
        assert 0.0 <= p.along <= oval.ds[p.index]
        assert p.s == pytest.approx((oval.s[p.index] + p.along) % oval.length, abs=1e-9)
        assert np.allclose(oval.fields_on_segment(names, p.index, p.along), oval.fields_at(names, p.s), rtol=0, atol=1e-9)


def test_window_is_spaced_in_time_and_yaw_continuous(circle):
    planner = Planner(circle, n_points=39, dt=0.08)
    w = planner.window(0.0, 0.0, 4 * np.pi + 0.01)  # the vehicle's yaw after two laps
    v = circle.v_ref[0]
    assert np.allclose(np.diff(w.s), v * 0.08, rtol=1e-6)
    assert w.yaw[0] == pytest.approx(4 * np.pi, abs=0.02)
    assert np.all(np.abs(np.diff(w.yaw)) < 0.1)
    assert np.allclose(np.hypot(w.x, w.y - 100.0), 100.0, atol=1e-2)


def test_retimed_window_accelerates_from_the_measured_speed(circle):
    """Constant a_max from v0 below the line's speed: v(t) = v0 + a t and s(t) = v0 t + a t^2 / 2
    exactly (v^2 = v0^2 + 2 a d), capped at v_ref once reached."""
    a, v_line = 2.0, circle.v_ref[0]
    v0 = v_line - 4.0
    planner = Planner(circle, n_points=39, dt=0.08, a_max=lambda v: np.full(np.shape(v), a))
    w = planner.window(0.0, 0.0, 0.0, v0)
    t = 0.08 * np.arange(39)
    t_cap = (v_line - v0) / a
    v_exp = np.minimum(v0 + a * t, v_line)
    s_exp = np.where(t < t_cap, v0 * t + 0.5 * a * t**2, v0 * t_cap + 0.5 * a * t_cap**2 + v_line * (t - t_cap))
    assert np.allclose(w.v, v_exp, atol=0.02)
    assert np.allclose(np.unwrap(w.s * 2 * np.pi / circle.length) * circle.length / (2 * np.pi), s_exp, atol=0.05)
    assert np.allclose(np.hypot(w.x, w.y - 100.0), 100.0, atol=1e-2)


def test_retimed_window_at_or_above_the_line_speed_is_the_line(circle):
    plain = Planner(circle, n_points=39, dt=0.08).window(0.0, 0.0, 0.0)
    retimed = Planner(circle, n_points=39, dt=0.08, a_max=lambda v: np.full(np.shape(v), 2.0))
    for v0 in (circle.v_ref[0], circle.v_ref[0] + 5.0):
        w = retimed.window(0.0, 0.0, 0.0, v0)
        assert np.allclose(w.s, plain.s, atol=1e-6) and np.allclose(w.v, plain.v, atol=1e-9)

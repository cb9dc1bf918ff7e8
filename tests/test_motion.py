"""Motion: trapezoidal speed profile, turn slow-down, decision periods."""

import numpy as np

from explore_env.world.motion import drive


def test_straight_line_matches_the_trapezoid_formula():
    d = drive(np.array([[0.0, 0.0], [20.0, 0.0]]), 0.0, 0.0, v_max=2.0, a_max=2.5)
    # accelerate 0.8 s over 0.8 m, cruise 18.4 m at 2 m/s, brake 0.8 s
    assert d.reached and np.isclose(d.distance_m, 20.0)
    assert np.isclose(d.time_s, 0.8 + 9.2 + 0.8, atol=1e-6)


def test_short_hop_is_a_triangle_profile():
    d = drive(np.array([[0.0, 0.0], [0.3, 0.0]]), 0.0, 0.0, v_max=2.0, a_max=2.5)
    assert np.isclose(d.time_s, 2 * np.sqrt(0.15 * 2 / 2.5), atol=1e-6)


def test_period_limits_time_and_speed_carries_over():
    path = np.array([[0.0, 0.0], [30.0, 0.0]])
    a = drive(path, 0.0, 0.0, duration_s=0.5)
    assert np.isclose(a.time_s, 0.5) and not a.reached
    assert np.isclose(a.distance_m, 0.5 * 2.5 * 0.25) and np.isclose(a.speed, 1.25)
    b = drive(np.array([a.pos, [30.0, 0.0]]), a.speed, a.heading, duration_s=0.5)
    # from 1.25 m/s: 0.3 s to reach 2 m/s, then cruise
    assert np.isclose(b.distance_m, 1.25 * 0.3 + 0.5 * 2.5 * 0.09 + 2.0 * 0.2, atol=1e-3)


def test_sharp_turns_cost_time_and_speed_never_exceeds_vmax():
    straight = drive(np.array([[0.0, 0.0], [20.0, 0.0]]), 0.0, 0.0)
    bent = drive(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 0.0, 0.0)
    assert np.isclose(bent.distance_m, straight.distance_m)
    assert bent.time_s > straight.time_s + 0.1
    for t in (0.2, 1.0, 3.0, 7.0):
        d = drive(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 0.0, 0.0, duration_s=t)
        assert d.speed <= 2.0 + 1e-9 and d.distance_m <= 2.0 * t + 1e-9


def test_sensing_every_half_metre():
    d = drive(np.array([[0.0, 0.0], [5.0, 0.0]]), 0.0, 0.0, sense_every_m=0.5)
    xs = np.array([p[0] for p in d.scans])
    assert len(d.scans) == 10 and np.allclose(np.diff(xs), 0.5)

"""The ROS node's yaw <-> quaternion conversions against an independent reference: quaternions composed by the
Hamilton product from axis rotations, and the rotation matrix they apply. Needs no ROS (the functions take any
object with x, y, z, w)."""

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from explore_env.robot.ros_node import quaternion_zw, yaw_of


def hamilton(a, b):
    """The product a b of quaternions given as (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def about(axis, angle):
    """The unit quaternion (w, x, y, z) of a rotation by ``angle`` about a unit ``axis``."""
    s = math.sin(angle / 2)
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def rotate(q, v):
    """v rotated by the unit quaternion q: q v q*."""
    w, x, y, z = hamilton(hamilton(q, (0.0, *v)), (q[0], -q[1], -q[2], -q[3]))
    return np.array([x, y, z])


def msg(q):
    return SimpleNamespace(w=q[0], x=q[1], y=q[2], z=q[3])


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(angles)
def test_a_yaw_sent_as_a_quaternion_turns_the_x_axis_by_that_yaw_and_comes_back(yaw):
    z, w = quaternion_zw(yaw)
    q = (w, 0.0, 0.0, z)
    assert math.isclose(w * w + z * z, 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(rotate(q, (1.0, 0.0, 0.0)), [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)
    back = yaw_of(msg(q))
    assert abs(math.remainder(back - yaw, 2 * math.pi)) < 1e-12
    assert -math.pi <= back <= math.pi


@given(angles, st.floats(-1.4, 1.4), st.floats(-math.pi, math.pi))
def test_the_yaw_of_a_tilted_robot_is_its_heading_about_the_vertical(yaw, pitch, roll):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (ROS's fixed-axis RPY): yaw_of gives yaw whatever the roll and pitch, and it is
    the heading of the body's x axis projected on the floor."""
    q = hamilton(hamilton(about((0, 0, 1), yaw), about((0, 1, 0), pitch)), about((1, 0, 0), roll))
    assert abs(math.remainder(yaw_of(msg(q)) - yaw, 2 * math.pi)) < 1e-9
    fwd = rotate(q, (1.0, 0.0, 0.0))
    assert abs(math.remainder(math.atan2(fwd[1], fwd[0]) - yaw, 2 * math.pi)) < 1e-9


def test_the_boundary_yaws():
    for yaw, z, w in ((0.0, 0.0, 1.0), (math.pi, 1.0, 0.0), (-math.pi, -1.0, 0.0), (math.pi / 2, math.sqrt(0.5),
                                                                                      math.sqrt(0.5))):
        zz, ww = quaternion_zw(yaw)
        assert math.isclose(zz, z, abs_tol=1e-15) and math.isclose(ww, w, abs_tol=1e-15)
    assert abs(abs(yaw_of(msg((0.0, 0.0, 0.0, 1.0)))) - math.pi) < 1e-15  # q and -q: the same half turn
    assert yaw_of(msg((-1.0, 0.0, 0.0, 0.0))) == 0.0  # -1 is the identity rotation

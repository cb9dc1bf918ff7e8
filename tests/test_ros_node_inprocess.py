"""The ROS node's message conversions in one process: ``ExplorerNode`` takes its ``rospy`` as an argument, so it
runs here against a recording stand-in for rospy (and for actionlib's client) with ROS's real message classes, no
master. Every message it publishes is checked against references that do not share its code: the online explorer
called directly with the arrays and the frame the message encodes, quaternions written out by hand, a map update
patched in with numpy slicing, and statuses that must name the problem. (``tests/test_ros_node.py`` runs the
node on a real master; this file is what mutation testing can reach, as it runs in the test's process.)"""

import math
import sys
import types

import numpy as np
import pytest

from explore_env.robot.online import OnlineExplorer
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot
from tests.test_ros_node import REQUIRE_ROS, WHY

if WHY:
    if REQUIRE_ROS:
        pytest.fail(f"EXPLORE_REQUIRE_ROS=1 but ROS 1 is missing: {WHY}", pytrace=False)
    pytest.skip(f"ROS 1's message packages are needed: {WHY}", allow_module_level=True)

import genpy
from actionlib_msgs.msg import GoalStatus
from map_msgs.msg import OccupancyGridUpdate
from nav_msgs.msg import OccupancyGrid, Odometry
from std_msgs.msg import Bool

from explore_env.robot import ros_node

RES = 0.2


class Pub:
    def __init__(self, topic, cls, queue_size, latch):
        self.topic, self.cls, self.queue_size, self.latch, self.msgs = topic, cls, queue_size, latch, []

    def publish(self, m):
        self.msgs.append(m)


class FakeRospy:
    """What ExplorerNode calls of rospy, recording: publishers keep what they published, subscribers and services
    are callables by name, the clock is ``t`` (set by the test), the timer is never started (the test ticks)."""

    def __init__(self, params):
        self.params, self.t = dict(params), 100.0
        self.pubs, self.subs, self.services, self.logs = {}, {}, {}, []
        self.throttles = []  # the period of every throttled log line
        self.wiring = []  # (kind, name, message class, queue size, latch) in the order the node made them
        rospy = self

        class Time:
            @staticmethod
            def now():
                return genpy.Time.from_sec(rospy.t)

            def __new__(cls, secs=0):
                return genpy.Time(secs)

        self.Time = Time

    def get_param(self, name, default):
        return self.params.get(name.lstrip("~"), default)

    def Publisher(self, topic, cls, queue_size=None, latch=False):
        self.pubs[topic] = Pub(topic, cls, queue_size, latch)
        self.wiring.append(("pub", topic, cls, queue_size, latch))
        return self.pubs[topic]

    def Subscriber(self, topic, cls, cb, queue_size=None):
        self.subs[topic] = cb
        self.wiring.append(("sub", topic, cls, queue_size, None))

    def Service(self, name, cls, handler):
        self.services[name] = handler
        self.wiring.append(("srv", name, cls, None, None))

    def Timer(self, period, cb):
        self.timer = (period, cb)

    def Duration(self, s):
        return float(s)

    def get_time(self):
        return self.t

    def resolve_name(self, name):
        return "/explorer/" + name[1:] if name.startswith("~") else name if name.startswith("/") else "/" + name

    def loginfo(self, m):
        self.logs.append(("info", m))

    def logwarn(self, m):
        self.logs.append(("warn", m))

    def logwarn_throttle(self, period, m):
        self.throttles.append(period)
        self.logs.append(("warn", m))

    def status(self):
        return self.pubs["~status"].msgs[-1].data


def quat_of(yaw):
    """(x, y, z, w) of a rotation by yaw about z, written out: cos and sin of the half angle."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def yaw_of_quat(q):
    """The rotation about z of a quaternion with x = y = 0, by hand."""
    assert q.x == 0.0 and q.y == 0.0
    return 2.0 * math.atan2(q.z, q.w)


def same_angle(a, b, tol=1e-9):
    return abs(math.remainder(a - b, 2 * math.pi)) < tol


def map_msg(grid, origin, frame="map"):
    ox, oy, oyaw = origin
    m = OccupancyGrid()
    m.header.frame_id = frame
    m.info.resolution = RES
    m.info.height, m.info.width = grid.shape
    m.info.origin.position.x, m.info.origin.position.y = ox, oy
    o = m.info.origin.orientation
    o.x, o.y, o.z, o.w = quat_of(oyaw)
    m.data = [int(v) for v in grid.ravel()]  # row-major, row 0 at the origin (nav_msgs/OccupancyGrid)
    return m


def odom_msg(x, y, yaw):
    m = Odometry()
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = quat_of(yaw)
    return m


def to_map(origin, p):
    """A point of the grid's own frame (x along its columns from its corner) in the map frame."""
    ox, oy, oyaw = origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    return np.array([ox + c * p[0] - s * p[1], oy + s * p[0] + c * p[1]])


def started(grid, pose, **params):
    """A node handed ``grid`` (identity origin) and the odometry pose, after its first tick."""
    n, rospy = node(**params)
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    return n, rospy


def node(**params):
    rospy = FakeRospy({"planner": "fael", "pose_source": "odom", "goal_mode": "topic", "sensor_range": 8.0, **params})
    return ros_node.ExplorerNode(rospy), rospy


@pytest.fixture(scope="module")
def world():
    """A 20 m Pillars map half explored by a simulated robot: its map (identity frame) and pose."""
    gm = make_scene("pillars", 2, width_m=20, height_m=20, res_m=RES)
    robot = SimRobot(gm, sensor_range_m=8.0, seed=2)
    ex = OnlineExplorer("fael", sensor_range_m=8.0)
    for _ in range(3):
        grid, res, origin = robot.map_message()
        g = ex.update(grid, res, origin, robot.pose(), scan_points=robot.take_scans())
        robot.follow(g.route)
    grid, _, _ = robot.map_message()
    return grid, np.asarray(robot.pose(), np.float64)


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (3.2, -1.7, 0.6), (-10.0, 5.0, -2.5), (0.4, 0.2, math.pi)])
def test_a_decision_through_messages_is_the_explorers_own_in_the_frame_the_map_encodes(world, origin):
    grid, pose = world
    p = to_map(origin, pose[:2])
    yaw = pose[2] + origin[2]
    ref_ex = OnlineExplorer("fael", sensor_range_m=8.0)
    ref = ref_ex.update(grid, RES, origin, (p[0], p[1], yaw))
    assert not ref.done and len(ref.route) >= 2
    n, rospy = node()
    rospy.subs["/map"](map_msg(grid, origin, frame="world"))
    rospy.subs["/odom"](odom_msg(p[0], p[1], yaw))
    n._tick(None)
    goal = rospy.pubs["/move_base_simple/goal"].msgs[-1]
    assert goal.header.frame_id == "world"  # the map's own frame (no ~map_frame given)
    assert goal.header.stamp == genpy.Time.from_sec(100.0)
    assert (goal.pose.position.x, goal.pose.position.y) == pytest.approx((ref.x, ref.y), abs=1e-9)
    last = ref.route[-1] - ref.route[-2]  # the goal faces along the route's last leg
    assert same_angle(yaw_of_quat(goal.pose.orientation), math.atan2(last[1], last[0]))
    path = rospy.pubs["~path"].msgs[-1]
    assert path.header.frame_id == "world"
    pts = np.array([(q.pose.position.x, q.pose.position.y) for q in path.poses])
    np.testing.assert_allclose(pts, ref.route, atol=1e-9)
    for k, q in enumerate(path.poses[:-1]):  # each pose of the path faces the next point
        d = ref.route[k + 1] - ref.route[k]
        assert same_angle(yaw_of_quat(q.pose.orientation), math.atan2(d[1], d[0]))
    assert rospy.status() == f"exploring: goal ({ref.x:.2f}, {ref.y:.2f})"
    markers = {m.ns: m for m in rospy.pubs["~candidates"].msgs[-1].markers}
    cand = np.array([(q.x, q.y) for q in markers["candidates"].points])
    np.testing.assert_allclose(cand, ref_ex.candidates_world(), atol=1e-9)
    assert [(q.x, q.y) for q in markers["goal"].points] == [pytest.approx((ref.x, ref.y), abs=1e-9)]
    assert markers[""].action == markers[""].DELETEALL  # the first marker clears the last decision's


def test_a_map_update_is_patched_in_where_numpy_slicing_puts_it(world):
    grid, _ = world
    n, rospy = node()
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rng = np.random.default_rng(0)
    block = rng.choice(np.array([-1, 0, 100], np.int8), size=(7, 11))
    u = OccupancyGridUpdate(x=13, y=5, width=11, height=7, data=[int(v) for v in block.ravel()])
    rospy.subs["/map_updates"](u)
    want = grid.copy()
    want[5:12, 13:24] = block  # rows y .. y+height, columns x .. x+width
    np.testing.assert_array_equal(n.grid, want)
    bad = OccupancyGridUpdate(x=grid.shape[1] - 2, y=0, width=5, height=1, data=[0] * 5)  # past the right edge
    rospy.subs["/map_updates"](bad)
    np.testing.assert_array_equal(n.grid, want)  # ignored
    assert rospy.logs[-1][0] == "warn" and "does not fit" in rospy.logs[-1][1]


def test_each_wait_and_refusal_is_said_in_the_status_with_what_is_wrong(world):
    grid, pose = world
    n, rospy = node(pose_timeout=2.0)
    n._tick(None)
    assert rospy.status() == "waiting for a map on /map"
    short = map_msg(grid, (0.0, 0.0, 0.0))
    short.data = short.data[:-3]
    rospy.subs["/map"](short)
    n._tick(None)
    h, w = grid.shape
    assert rospy.status() == (f"map refused: the map message's size does not match its data: width {w} x height {h}"
                              f" = {w * h} cells, data has {w * h - 3}")
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    n._tick(None)
    assert rospy.status() == "waiting for a pose on /odom"
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    rospy.t += 2.5  # the pose is older than ~pose_timeout
    n._tick(None)
    assert rospy.status() == "pose stale: the last pose from odometry is 2 s old (~pose_timeout 2.0)"
    rospy.subs["/odom"](odom_msg(float("nan"), pose[1], pose[2]))
    n._tick(None)
    assert rospy.status().startswith("pose refused: not finite (nan, ")
    rospy.subs["/odom"](odom_msg(-50.0, -50.0, 0.0))  # outside the map
    n._tick(None)
    assert rospy.status().startswith("pose refused: pose (-50.000, -50.000) is outside the map")
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    assert rospy.status().startswith("exploring: goal (")
    rospy.subs["~resume"](Bool(data=False))
    n._tick(None)
    assert rospy.status() == "paused (resume: rostopic pub -1 /explorer/resume std_msgs/Bool true)"
    rospy.subs["~resume"](Bool(data=True))
    n._tick(None)
    assert rospy.status().startswith("exploring: goal (")


class FakeClient:
    """actionlib's SimpleActionClient as the node uses it: the server answers; goals and cancels are recorded."""

    def __init__(self, name, action):
        self.name, self.action, self.goals, self.cancels = name, action, [], 0

    def wait_for_server(self, _timeout):
        return True

    def send_goal(self, goal, done_cb):
        self.goals.append((goal, done_cb))

    def cancel_goal(self):
        self.cancels += 1


def test_through_move_base_an_aborted_goal_is_blacklisted_and_a_late_result_is_ignored(world, monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    grid, pose = world
    n, rospy = node(goal_mode="auto", blacklist_radius=1.0)
    assert n.mode == "action" and n.client.name == "move_base"
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    (first, done_first), = n.client.goals
    gx, gy = first.target_pose.pose.position.x, first.target_pose.pose.position.y
    assert first.target_pose.header.frame_id == "map"
    assert "/move_base_simple/goal" not in rospy.pubs or not rospy.pubs["/move_base_simple/goal"].msgs
    done_first(GoalStatus.ABORTED, None)  # move_base gives up on it
    n._tick(None)
    assert rospy.pubs["~status"].msgs[-2].data == f"goal blacklisted: ({gx:.2f}, {gy:.2f}): move_base aborted it"
    assert len(n.blacklist) == 1 and (n.blacklist.entries[0].x, n.blacklist.entries[0].y) == (gx, gy)
    second, done_second = n.client.goals[-1]
    sx, sy = second.target_pose.pose.position.x, second.target_pose.pose.position.y
    assert math.hypot(sx - gx, sy - gy) > 1.0  # no goal inside the blacklisted disc
    assert rospy.status() == f"exploring: goal ({sx:.2f}, {sy:.2f}); 1 goal blacklisted"
    markers = {m.ns: m for m in rospy.pubs["~candidates"].msgs[-1].markers}
    black = markers["blacklist"]  # a flat red disc of the blacklist's diameter at the given-up goal
    assert [(q.x, q.y) for q in black.points] == [(gx, gy)]
    assert (black.scale.x, black.scale.y, black.scale.z) == (2.0, 2.0, 0.05) and black.color.r == 1.0
    for ns, size in (("candidates", 0.3), ("goal", 0.6)):
        m = markers[ns]
        assert (m.scale.x, m.scale.y, m.scale.z) == (size, size, size) and m.pose.orientation.w == 1.0
        assert m.header.frame_id == "map" and m.type == m.SPHERE_LIST and m.action == m.ADD
    done_first(GoalStatus.ABORTED, None)  # a late result for the replaced goal: nothing happens
    n._tick(None)
    assert len(n.blacklist) == 1
    done_second(GoalStatus.REJECTED, None)
    n._tick(None)
    assert len(n.blacklist) == 2 and "move_base rejected it" in rospy.pubs["~status"].msgs[-2].data
    assert rospy.status().endswith("; 2 goals blacklisted")
    reply = rospy.services["~reset"](None)
    assert reply.success and reply.message == "started over: the map, the goal and 2 blacklisted goals forgotten"
    assert len(n.blacklist) == 0 and n.explorer.res_m is None


def test_an_unchanged_status_goes_out_again_only_after_the_status_period_and_a_new_one_at_once():
    n, rospy = node(status_period=1.0)
    pub = rospy.pubs["~status"]
    assert [m.data for m in pub.msgs] == ["waiting for a map on /map"] and pub.latch  # said once at the start
    n._tick(None)  # the same text, at the same time: not again
    rospy.t += 0.99
    n._tick(None)
    assert len(pub.msgs) == 1
    rospy.t += 0.01  # a full period since it last went out
    n._tick(None)
    assert len(pub.msgs) == 2
    n._say("something else")  # a new text goes out at once
    assert [m.data for m in pub.msgs][-1] == "something else" and len(pub.msgs) == 3
    n._say("something else", force=True)
    assert len(pub.msgs) == 4


def test_map_messages_at_the_size_checks_boundaries(world):
    grid, _ = world
    n, rospy = node()
    rospy.subs["/map_updates"](OccupancyGridUpdate(x=0, y=0, width=1, height=1, data=[0]))
    assert n.grid is None and rospy.logs[-1] == ("warn", "explorer: a map update before any map: ignored")
    empty = map_msg(np.zeros((5, 0), np.int8), (0.0, 0.0, 0.0))
    rospy.subs["/map"](empty)
    assert n.grid is None and n.map_error == ("the map message's size does not match its data: width 0 x height 5 "
                                              "= 0 cells, data has 0")
    flat = map_msg(np.zeros((0, 4), np.int8), (0.0, 0.0, 0.0))
    rospy.subs["/map"](flat)
    assert n.grid is None and "width 4 x height 0" in n.map_error
    column = map_msg(np.zeros((6, 1), np.int8), (1.0, 2.0, 0.0))  # one cell wide: a map, however small
    rospy.subs["/map"](column)
    assert n.map_error == "" and n.grid.shape == (6, 1) and n.grid.dtype == np.int8
    assert n.map_info == ("map", RES, (1.0, 2.0, 0.0))
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    u = OccupancyGridUpdate(x=0, y=0, width=2, height=1, data=[-1, 100])
    rospy.subs["/map_updates"](u)
    assert n.grid.dtype == np.int8 and n.grid[0, 0] == -1 and n.grid[0, 1] == 100
    rospy.subs["/map_updates"](OccupancyGridUpdate(x=0, y=0, width=1, height=1, data=[101]))
    assert n.grid[0, 0] == -1 and "must be -1 (unknown) or 0-100" in rospy.logs[-1][1]


def test_the_nodes_topics_types_queues_and_latches_and_the_settings_it_hands_on():
    """The interface the module docstring promises a robot team, as a table written out here: latched status, path
    and markers, a 50-deep queue for the map's updates, the goal topic unlatched; and every parameter reaching the
    part that uses it."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from std_msgs.msg import String
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import MarkerArray

    n, rospy = node(map_topic="/slam/map", odom_topic="/robot/odom", goal_topic="/nav/goal", decision_hz=4.0,
                    robot_radius=0.3, sensor_range=9.5, threads=2, blacklist_radius=1.7, blacklist_forget=0.4,
                    goal_tolerance=0.8, progress_timeout=12.0, min_progress=0.3, resend_period=5.0)
    assert rospy.wiring == [
        ("pub", "~status", String, 10, True),
        ("pub", "/nav/goal", PoseStamped, 1, False),
        ("pub", "~path", Path, 1, True),
        ("pub", "~candidates", MarkerArray, 1, True),
        ("sub", "/slam/map", OccupancyGrid, 1, None),
        ("sub", "/slam/map_updates", OccupancyGridUpdate, 50, None),
        ("sub", "~resume", Bool, 1, None),
        ("srv", "~reset", Trigger, None, None),
        ("sub", "/robot/odom", Odometry, 1, None),
    ]
    assert rospy.timer[0] == pytest.approx(0.25)
    assert [m.data for m in rospy.pubs["~status"].msgs] == ["waiting for a map on /slam/map"]
    ex = n.explorer
    assert (ex.planner_name, ex.robot_radius_m, ex.sensor_range_m, ex.decision_hz) == ("fael", 0.3, 9.5, 4.0)
    assert (n.blacklist.radius_m, n.blacklist.forget_fraction) == (1.7, 0.4)
    k = n.keeper
    assert (k.tolerance_m, k.progress_timeout_s, k.min_progress_m, k.resend_period_s) == (0.8, 12.0, 0.3, 5.0)
    assert (n.paused, n.map_error, n.done_reason, n.init_pose, n.returning, n.sent) == (False, "", "", None, None, 0)
    assert n.mode == "topic" and n.client is None


def room_grid(known_all: bool):
    """A walled 8 x 6 m room (0.2 m cells): every cell known when ``known_all``, else only its left half."""
    g = np.full((30, 40), 0, np.int8)
    g[0, :] = g[-1, :] = 100
    g[:, 0] = g[:, -1] = 100
    if not known_all:
        g[1:-1, 20:-1] = -1
    return g


def test_when_done_it_says_why_and_with_return_to_init_drives_back_to_its_first_pose():
    n, rospy = node(return_to_init=True, goal_tolerance=0.5)
    goals = rospy.pubs["/move_base_simple/goal"]
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.7))  # the first pose: where it must come back to
    n._tick(None)
    assert rospy.status().startswith("exploring: goal (") and len(goals.msgs) == 1
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))  # the room is all known: nothing left
    rospy.subs["/odom"](odom_msg(6.0, 4.0, 0.0))
    n._tick(None)
    done = ("done: no reachable frontier is left: exploration is complete; returning to the start "
            "(1.50, 3.00)")
    assert rospy.status() == done
    back = goals.msgs[-1]
    assert len(goals.msgs) == 2 and (back.pose.position.x, back.pose.position.y) == (1.5, 3.0)
    assert same_angle(yaw_of_quat(back.pose.orientation), 0.7)  # facing as it started
    assert ("info", "explorer: done: no reachable frontier is left: exploration is complete") in rospy.logs
    n._tick(None)  # still on its way: the goal is not sent again
    assert len(goals.msgs) == 2 and rospy.status() == done
    rospy.subs["/odom"](odom_msg(1.8, 3.3, 0.0))  # within ~goal_tolerance of the start
    n._tick(None)
    assert rospy.status() == "done: no reachable frontier is left: exploration is complete; back at the start"
    assert len(goals.msgs) == 2
    markers = {m.ns for m in rospy.pubs["~candidates"].msgs[-1].markers}
    assert "goal" not in markers  # done: no goal marker


def test_when_done_without_return_to_init_it_stays_and_says_so():
    n, rospy = node()
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(2.0, 2.0, 0.0))
    n._tick(None)
    assert rospy.status() == "done: no reachable frontier is left: exploration is complete"
    assert not rospy.pubs["/move_base_simple/goal"].msgs and n.returning is None


class FakeTfBuffer:
    """tf2_ros.Buffer as the node uses it: one transform to hand out, or an error to raise."""

    def __init__(self):
        self.transform, self.error, self.asked = None, None, []

    def lookup_transform(self, target, source, time, timeout):
        self.asked.append((target, source, time, timeout))
        if self.error is not None:
            raise self.error
        return self.transform


def test_the_pose_from_tf_is_the_transform_map_to_base_and_its_age_is_the_stamps(world, monkeypatch):
    from geometry_msgs.msg import TransformStamped

    buf = FakeTfBuffer()
    monkeypatch.setitem(sys.modules, "tf2_ros", types.SimpleNamespace(Buffer=lambda: buf,
                                                                       TransformListener=lambda b: ("listening", b)))
    grid, pose = world
    n, rospy = node(pose_source="tf", base_frame="base_footprint", pose_timeout=2.0)
    assert n.tf_listener == ("listening", buf)
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0), frame="odom_map"))
    buf.error = RuntimeError("frame base_footprint does not exist")
    n._tick(None)
    assert rospy.status() == ("waiting for a pose: no tf odom_map -> base_footprint: frame base_footprint does not "
                              "exist")
    target, source, _, timeout = buf.asked[-1]
    assert (target, source, timeout) == ("odom_map", "base_footprint", 0.05)  # the map's frame to the robot's
    t = TransformStamped()
    t.transform.translation.x, t.transform.translation.y = float(pose[0]), float(pose[1])
    q = t.transform.rotation
    q.x, q.y, q.z, q.w = quat_of(pose[2])
    t.header.stamp = genpy.Time.from_sec(rospy.t - 3.0)  # three seconds old
    buf.error, buf.transform = None, t
    n._tick(None)
    assert rospy.status() == "pose stale: the last pose from tf odom_map -> base_footprint is 3 s old (~pose_timeout 2.0)"
    t.header.stamp = genpy.Time(0)  # a static transform: no age
    n._tick(None)
    ref = OnlineExplorer("fael", sensor_range_m=8.0).update(grid, RES, (0.0, 0.0, 0.0), tuple(pose))
    goal = rospy.pubs["/move_base_simple/goal"].msgs[-1]
    assert goal.header.frame_id == "odom_map"
    assert (goal.pose.position.x, goal.pose.position.y) == pytest.approx((ref.x, ref.y), abs=1e-9)
    t.header.stamp = genpy.Time.from_sec(rospy.t - 1.5)  # younger than the timeout
    n._tick(None)
    assert rospy.status().startswith("exploring: goal (")
    t.transform.translation.x = float("nan")
    n._tick(None)
    assert rospy.status().startswith("pose refused: not finite (") and "from tf odom_map -> base_footprint" in \
        rospy.status()


def test_pausing_cancels_move_bases_goal_once_and_results_other_than_failures_blacklist_nothing(world, monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    grid, pose = world
    n, rospy = started(grid, pose, goal_mode="action")
    assert len(n.client.goals) == 1 and n.keeper.active is not None
    rospy.subs["~resume"](Bool(data=False))
    assert n.client.cancels == 1 and n.keeper.active is None and n.paused
    assert ("info", "explorer: paused") in rospy.logs
    assert rospy.status() == "paused (resume: rostopic pub -1 /explorer/resume std_msgs/Bool true)"
    rospy.subs["~resume"](Bool(data=False))  # paused again: nothing more to cancel or say
    assert n.client.cancels == 1 and rospy.logs.count(("info", "explorer: paused")) == 1
    n._tick(None)
    assert len(n.client.goals) == 1  # no goal while paused
    rospy.subs["~resume"](Bool(data=True))
    assert not n.paused and ("info", "explorer: resumed") in rospy.logs
    n._tick(None)
    (_, done), = n.client.goals[1:]
    done(GoalStatus.SUCCEEDED, None)
    n._tick(None)
    assert len(n.blacklist) == 0 and len(n.client.goals) == 3  # reached: the next goal goes out at once
    _, done = n.client.goals[-1]
    done(GoalStatus.LOST, None)
    n._tick(None)
    assert len(n.blacklist) == 0
    assert ("warn", "explorer: move_base lost the goal (its action server went away?)") in rospy.logs


class LateServer(FakeClient):
    """A move_base action server that answers only once ``up`` is set; each wait's timeout is recorded."""

    up = False
    waits = []

    def wait_for_server(self, timeout):
        LateServer.waits.append(timeout)
        return LateServer.up


def test_the_goal_modes_with_and_without_move_bases_server_and_what_each_says(world, monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=LateServer))
    LateServer.up, LateServer.waits = False, []
    n, rospy = node(goal_mode="auto", action_wait=1.5, move_base_action="nav/move_base")
    assert n.mode == "topic" and n.client is None and LateServer.waits == [1.5]
    assert rospy.logs == [
        ("info", "explorer: no move_base action server at /nav/move_base within 1.5 s: goals go out on "
                 "/move_base_simple/goal (no results)"),
        ("info", "explorer: fael at 2.0 Hz, pose from odom, goals by topic")]
    n, rospy = node(goal_mode="action", action_wait=0.5)  # action only: it waits for the server, sending nothing
    assert n.mode == "action" and isinstance(n.client, LateServer) and n.client.name == "move_base"
    assert rospy.logs == [("warn", "explorer: no action server at /move_base yet: waiting for it"),
                          ("info", "explorer: fael at 2.0 Hz, pose from odom, goals by action")]
    grid, pose = world
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    assert rospy.status() == "waiting for move_base's action server /move_base" and not n.client.goals
    assert LateServer.waits[-1] == 0.001 and rospy.logs[-1] == ("warn", "explorer: " + rospy.status())
    LateServer.up = True
    n._tick(None)
    assert len(n.client.goals) == 1 and rospy.status().startswith("exploring: goal (")
    LateServer.up = False  # the server goes away mid-goal: the goal is forgotten, not cancelled on a dead server
    n._tick(None)
    assert n.keeper.active is None and n.client.cancels == 0
    LateServer.up = True
    n, rospy = node(goal_mode="auto")
    assert n.mode == "action" and rospy.logs[0] == ("info", "explorer: goals go to move_base's action /move_base")


def test_a_map_with_another_resolution_or_yaw_starts_over_and_the_same_yaw_turned_once_around_does_not(world):
    grid, pose = world
    n, rospy = started(grid, pose, blacklist_radius=1.0)
    gx, gy = n.keeper.active
    n.blacklist.add(gx, gy, "test", n.explorer)
    turned = map_msg(grid, (0.0, 0.0, 2 * math.pi))  # the same frame: no start-over
    rospy.subs["/map"](turned)
    n._tick(None)
    assert len(n.blacklist) == 1 and not [m for m in rospy.logs if "starting a new map" in m[1]]
    nudged = map_msg(grid, (0.0, 0.0, 5e-7))  # under the 1e-6 rad tolerance
    rospy.subs["/map"](nudged)
    n._tick(None)
    assert len(n.blacklist) == 1
    q = to_map((0.0, 0.0, 0.1), pose[:2])  # the map turned by 0.1 rad: the robot where the turned grid puts it
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.1)))
    rospy.subs["/odom"](odom_msg(q[0], q[1], pose[2] + 0.1))
    n._tick(None)
    assert ("warn", "explorer: the map's resolution or origin yaw changed (0.2 m, 0.000 rad -> 0.2 m, 0.100 rad): "
                    "starting a new map") in rospy.logs
    assert len(n.blacklist) == 0 and n.explorer.yaw == pytest.approx(0.1)
    coarse = map_msg(grid[::2, ::2].copy(), (0.0, 0.0, 0.1))
    coarse.info.resolution = 0.4
    rospy.subs["/map"](coarse)
    n._tick(None)
    assert ("warn", "explorer: the map's resolution or origin yaw changed (0.2 m, 0.100 rad -> 0.4 m, 0.100 rad): "
                    "starting a new map") in rospy.logs
    assert n.explorer.res_m == 0.4


def test_a_goal_without_progress_for_the_progress_timeout_is_given_up_but_not_the_way_back(world):
    grid, pose = world
    n, rospy = started(grid, pose, progress_timeout=5.0, min_progress=0.2, blacklist_radius=1.0)
    gx, gy = n.keeper.active
    rospy.t += 5.0  # exactly the timeout: not yet
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    assert len(n.blacklist) == 0 and n.keeper.active == (gx, gy)
    rospy.t += 1.0
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    said = [m.data for m in rospy.pubs["~status"].msgs]
    assert f"goal blacklisted: ({gx:.2f}, {gy:.2f}): no progress for 6 s (~progress_timeout 5.0)" in said
    assert ("warn", f"explorer: goal blacklisted: ({gx:.2f}, {gy:.2f}): no progress for 6 s (~progress_timeout "
                    "5.0)") in rospy.logs
    assert len(n.blacklist) == 1 and n.keeper.active != (gx, gy)
    # on the way back to the start nothing is given up, however long it takes
    m, rospy = node(progress_timeout=5.0, return_to_init=True)
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(2.0, 2.0, 0.0))
    m._tick(None)
    rospy.subs["/odom"](odom_msg(5.0, 4.0, 0.0))
    m._tick(None)
    assert m.returning == "sent"
    rospy.t += 60.0
    rospy.subs["/odom"](odom_msg(5.0, 4.0, 0.0))
    m._tick(None)
    assert len(m.blacklist) == 0 and m.returning == "sent"


def test_the_markers_colours_sizes_and_points_and_none_without_visualize(world):
    grid, pose = world
    n, rospy = started(grid, pose, blacklist_radius=0.8)
    gx, gy = n.keeper.active
    n.blacklist.add(gx, gy, "test", n.explorer)
    rospy.t += 1.0
    n._tick(None)
    out = rospy.pubs["~candidates"].msgs[-1].markers
    assert [m.ns for m in out] == ["", "candidates", "goal", "blacklist"]
    assert out[0].header.frame_id == "map"
    want = {"candidates": ((0.1, 0.8, 0.2, 0.9), (0.3, 0.3, 0.3)), "goal": ((0.1, 0.3, 1.0, 1.0), (0.6, 0.6, 0.6)),
            "blacklist": ((1.0, 0.1, 0.1, 0.4), (1.6, 1.6, 0.05))}
    for m in out[1:]:
        rgba, scale = want[m.ns]
        assert (m.color.r, m.color.g, m.color.b, m.color.a) == pytest.approx(rgba)
        assert (m.scale.x, m.scale.y, m.scale.z) == pytest.approx(scale)
        assert m.id == 0 and m.type == m.SPHERE_LIST and m.action == m.ADD
        assert m.header.stamp == genpy.Time.from_sec(101.0) and m.pose.orientation.w == 1.0
        assert m.points and all(p.z == 0.0 for p in m.points)
    assert [(p.x, p.y) for p in out[3].points] == [(gx, gy)]
    quiet, rospy = started(grid, pose, visualize=False)
    assert rospy.status().startswith("exploring: goal (") and not rospy.pubs["~candidates"].msgs


def test_done_through_move_base_cancels_its_goal_once_and_says_why_once(monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    n, rospy = node(goal_mode="action")
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.7))
    n._tick(None)
    assert len(n.client.goals) == 1 and n.client.cancels == 0
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    n._tick(None)
    n._tick(None)
    assert n.client.cancels == 1 and n.keeper.active is None and len(n.client.goals) == 1
    said = [m for m in rospy.logs if m[1].startswith("explorer: done")]
    assert said == [("info", "explorer: done: no reachable frontier is left: exploration is complete")]
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))  # unknown again: exploring, then done again
    n._tick(None)
    assert rospy.status().startswith("exploring") and n.done_reason == "" and len(n.client.goals) == 2
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    n._tick(None)
    assert n.client.cancels == 2 and len([m for m in rospy.logs if m[1].startswith("explorer: done")]) == 2


@pytest.mark.parametrize("timeout, age", [(0.0, 1000.0), (2.0, 2.0)])  # no timeout; exactly as old as it
def test_an_old_pose_is_used_without_a_timeout_or_at_it_and_a_missing_one_cancels_the_goal(world, timeout, age):
    grid, pose = world
    n, rospy = node(pose_timeout=timeout)
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    rospy.t += age
    n._tick(None)
    assert rospy.status().startswith("exploring: goal (") and n.keeper.active is not None
    n.odom = None
    n._tick(None)
    assert n.keeper.active is None and rospy.status() == "waiting for a pose on /odom"
    assert rospy.logs[-1] == ("warn", "explorer: waiting for a pose on /odom")


def test_every_warning_is_throttled_to_five_seconds_and_says_whether_the_map_or_the_pose_was_refused(world):
    grid, pose = world
    n, rospy = node()
    rospy.subs["/map_updates"](OccupancyGridUpdate(x=0, y=0, width=1, height=1, data=[0]))  # before any map
    walls = np.full(grid.shape, 100, np.int8)  # no free cell: the explorer refuses the map
    rospy.subs["/map"](map_msg(walls, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    assert rospy.status().startswith("map refused: the map has no free cell")
    assert rospy.logs[-1] == ("warn", "explorer: " + rospy.status())
    stone = grid.copy()
    r, c = int(pose[1] / RES), int(pose[0] / RES)
    stone[r - 10:r + 11, c - 10:c + 11] = 100  # the robot deep inside a wall: the pose is refused, not the map
    rospy.subs["/map"](map_msg(stone, (0.0, 0.0, 0.0)))
    n._tick(None)
    assert rospy.status().startswith("pose refused: the robot stands on an occupied cell")
    assert rospy.logs[-1] == ("warn", "explorer: " + rospy.status())
    short = map_msg(grid, (0.0, 0.0, 0.0))
    short.data = short.data[:-1]
    rospy.subs["/map"](short)
    n._tick(None)
    assert rospy.status().startswith("map refused: the map message's size") and rospy.logs[-1][1].endswith(
        rospy.status())
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/map_updates"](OccupancyGridUpdate(x=0, y=0, width=2, height=1, data=[0]))  # the wrong size
    assert rospy.throttles and all(p == 5.0 for p in rospy.throttles)
    assert len(rospy.throttles) == len([m for m in rospy.logs if m[0] == "warn"])


def half_room_goal_aborted(**params):
    """A node through move_base in the half-known room, its first goal aborted by move_base and given up."""
    n, rospy = node(goal_mode="action", **params)
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.0))
    n._tick(None)
    (first, done), = n.client.goals
    done(GoalStatus.ABORTED, None)
    n._tick(None)
    return n, rospy, (first.target_pose.pose.position.x, first.target_pose.pose.position.y)


def test_a_blocked_explorer_says_so_and_cancels_nothing_more(monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    n, rospy, (gx, gy) = half_room_goal_aborted(blacklist_radius=30.0)  # a disc over the whole room
    e, = n.blacklist.entries
    assert (e.x, e.y, e.why) == (gx, gy, "move_base aborted it") and len(e.classes)
    assert len(n.explorer.candidates_world()) == 0 and rospy.status().startswith("blocked: all ")
    assert rospy.status().endswith("reachable viewpoints are blacklisted; waiting for the map to change (or ~reset)")
    assert rospy.logs[-1] == ("warn", "explorer: " + rospy.status())
    # the give-up cancelled the aborted goal; blocked, with nothing active, cancels and sends nothing more
    assert n.client.cancels == 1 and len(n.client.goals) == 1


def test_a_blacklisted_goal_whose_surroundings_changed_is_forgotten(monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    n, rospy, (gx, gy) = half_room_goal_aborted(blacklist_radius=1.0)
    assert len(n.blacklist) == 1
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))  # the unknown half around it is known now
    n._tick(None)
    assert ("info", f"explorer: the map changed around ({gx:.2f}, {gy:.2f}): no longer blacklisted") in rospy.logs
    assert len(n.blacklist) == 0


def test_a_goal_resent_every_resend_period_keeps_its_progress_clock(world):
    grid, pose = world
    n, rospy = node(resend_period=2.0, progress_timeout=5.0, blacklist_radius=1.0, pose_timeout=0.0)
    goals = rospy.pubs["/move_base_simple/goal"]
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    gx, gy = n.keeper.active
    rospy.t += 1.9
    n._tick(None)
    assert len(goals.msgs) == 1 and n.sent == 1
    rospy.t += 0.1  # the resend period: the same goal again, its clock running on
    n._tick(None)
    assert len(goals.msgs) == 2 and n.sent == 2
    assert (goals.msgs[1].pose.position.x, goals.msgs[1].pose.position.y) == (gx, gy)
    rospy.t += 3.5  # 5.5 s since the goal was first sent, 3.5 since it was resent
    n._tick(None)
    said = [m.data for m in rospy.pubs["~status"].msgs]
    assert f"goal blacklisted: ({gx:.2f}, {gy:.2f}): no progress for 6 s (~progress_timeout 5.0)" in said


def test_a_map_without_a_frame_is_the_map_frame_and_the_path_carries_the_frame_and_stamp(world):
    grid, pose = world
    n, rospy = node()
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0), frame=""))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    n._tick(None)
    assert rospy.pubs["/move_base_simple/goal"].msgs[-1].header.frame_id == "map"
    path = rospy.pubs["~path"].msgs[-1]
    assert all(q.header.frame_id == "map" and q.header.stamp == genpy.Time.from_sec(100.0) for q in path.poses)
    m, rospy = node(map_frame="odom")  # ~map_frame wins over the message's
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0), frame="world"))
    rospy.subs["/odom"](odom_msg(pose[0], pose[1], pose[2]))
    m._tick(None)
    assert rospy.pubs["/move_base_simple/goal"].msgs[-1].header.frame_id == "odom"


def test_a_goal_on_a_two_point_route_faces_along_it_not_as_the_robot_does():
    n, rospy = node()
    g = room_grid(False)
    rospy.subs["/map"](map_msg(g, (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(3.0, 3.0, 2.5))  # facing away from the frontier at x = 4 m
    n._tick(None)
    path = rospy.pubs["~path"].msgs[-1]
    goal = rospy.pubs["/move_base_simple/goal"].msgs[-1]
    pts = np.array([(q.pose.position.x, q.pose.position.y) for q in path.poses])
    assert len(pts) == 2  # a straight line across the open room
    d = pts[1] - pts[0]
    assert same_angle(yaw_of_quat(goal.pose.orientation), math.atan2(d[1], d[0]))
    assert not same_angle(math.atan2(d[1], d[0]), 2.5, tol=0.1)


def test_the_same_yaw_again_and_the_same_angle_across_pi_do_not_start_over(world):
    grid, pose = world
    for first, again in ((0.1, 0.1), (math.pi - 1e-9, -math.pi + 1e-9)):
        n, rospy = node()
        q = to_map((0.0, 0.0, first), pose[:2])
        rospy.subs["/map"](map_msg(grid, (0.0, 0.0, first)))
        rospy.subs["/odom"](odom_msg(q[0], q[1], pose[2] + first))
        n._tick(None)
        n.blacklist.add(*n.keeper.active, "test", n.explorer)
        q = to_map((0.0, 0.0, again), pose[:2])
        rospy.subs["/map"](map_msg(grid, (0.0, 0.0, again)))
        rospy.subs["/odom"](odom_msg(q[0], q[1], pose[2] + again))
        n._tick(None)
        assert len(n.blacklist) == 1 and not [m for m in rospy.logs if "starting a new map" in m[1]], (first, again)
        assert rospy.status().startswith("exploring: goal (")


def test_the_way_back_ends_within_the_goal_tolerance_in_both_coordinates_or_when_move_base_succeeds(monkeypatch):
    tol = math.hypot(1.8 - 1.5, 3.4 - 3.0)  # exactly the distance of the last pose below
    n, rospy = node(return_to_init=True, goal_tolerance=tol)
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.7))
    n._tick(None)
    rospy.t += 1.0
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(6.0, 4.0, 0.0))
    n._tick(None)
    back = rospy.pubs["/move_base_simple/goal"].msgs[-1]
    assert back.header.frame_id == "map" and back.header.stamp == genpy.Time.from_sec(101.0)
    for x, y in ((1.5 + tol + 0.01, 3.0), (1.5, 3.0 + tol + 0.01)):  # near in one coordinate only: not back
        rospy.subs["/odom"](odom_msg(x, y, 0.0))
        n._tick(None)
        assert n.returning == "sent", (x, y)
    rospy.subs["/odom"](odom_msg(1.8, 3.4, 0.0))  # at exactly the tolerance: back
    n._tick(None)
    assert n.returning == "back"
    # through move_base: its success is the arrival, wherever the pose says the robot is
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    m, rospy = node(return_to_init=True, goal_mode="action")
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.7))
    m._tick(None)
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(6.0, 4.0, 0.0))
    m._tick(None)
    assert m.returning == "sent" and m.client.cancels == 1  # the exploring goal cancelled, the way back sent
    back, done = m.client.goals[-1]
    assert (back.target_pose.pose.position.x, back.target_pose.pose.position.y) == (1.5, 3.0)
    done(GoalStatus.SUCCEEDED, None)
    m._tick(None)
    assert m.returning == "back" and rospy.status().endswith("; back at the start")


def test_done_by_topic_keeps_the_last_goal_tracked_as_nothing_is_cancelled():
    n, rospy = node()
    rospy.subs["/map"](map_msg(room_grid(False), (0.0, 0.0, 0.0)))
    rospy.subs["/odom"](odom_msg(1.5, 3.0, 0.7))
    n._tick(None)
    last = n.keeper.active
    rospy.subs["/map"](map_msg(room_grid(True), (0.0, 0.0, 0.0)))
    n._tick(None)
    assert rospy.status().startswith("done: ") and n.keeper.active == last


def test_a_pause_with_no_goal_cancels_nothing_and_each_pause_says_so_again(monkeypatch):
    monkeypatch.setitem(sys.modules, "actionlib", types.SimpleNamespace(SimpleActionClient=FakeClient))
    n, rospy = node(goal_mode="action")
    from move_base_msgs.msg import MoveBaseAction
    assert n.client.action is MoveBaseAction
    rospy.subs["~resume"](Bool(data=False))
    assert n.client.cancels == 0 and n.paused
    paused = [m.data for m in rospy.pubs["~status"].msgs].count(rospy.status())
    rospy.subs["~resume"](Bool(data=True))
    rospy.subs["~resume"](Bool(data=False))  # the same text again, at the same time: said again all the same
    assert [m.data for m in rospy.pubs["~status"].msgs].count(rospy.status()) == paused + 1
    reply = rospy.services["~reset"](None)
    assert ("info", "explorer: " + reply.message) in rospy.logs


def test_the_tf_lookup_asks_for_the_latest_transform_and_a_stamp_just_after_zero_is_old(world, monkeypatch):
    from geometry_msgs.msg import TransformStamped

    buf = FakeTfBuffer()
    monkeypatch.setitem(sys.modules, "tf2_ros", types.SimpleNamespace(Buffer=lambda: buf,
                                                                       TransformListener=lambda b: None))
    grid, pose = world
    n, rospy = node(pose_source="tf", pose_timeout=0.5)
    rospy.subs["/map"](map_msg(grid, (0.0, 0.0, 0.0)))
    t = TransformStamped()
    t.transform.translation.x, t.transform.translation.y = float(pose[0]), float(pose[1])
    q = t.transform.rotation
    q.x, q.y, q.z, q.w = quat_of(pose[2])
    buf.transform = t  # stamp 0: a static transform, never stale
    n._tick(None)
    assert buf.asked[-1][2] == genpy.Time(0) and rospy.status().startswith("exploring: goal (")
    t.header.stamp = genpy.Time.from_sec(0.5)  # a real stamp, 99.5 s old
    n._tick(None)
    assert rospy.status() == ("pose stale: the last pose from tf map -> base_link is 100 s old (~pose_timeout "
                              "0.5)")
    t.header.stamp = genpy.Time.from_sec(rospy.t - 0.8)  # older than a timeout under 1 s
    n._tick(None)
    assert rospy.status().startswith("pose stale:")
    t.header.stamp = genpy.Time(0)
    t.transform.translation.y = float("nan")
    n._tick(None)
    x = float(pose[0])
    assert rospy.status().startswith(f"pose refused: not finite ({x}, nan, yaw ")  # each coordinate in its place
    assert rospy.status().endswith(") from tf map -> base_link")


def test_a_one_row_map_is_a_map(world):
    n, rospy = node()
    rospy.subs["/map"](map_msg(np.zeros((1, 6), np.int8), (0.0, 0.0, 0.0)))
    assert n.map_error == "" and n.grid.shape == (1, 6)


def test_the_timer_ticks_the_node_and_the_settings_reach_a_policy_explorer(tmp_path):
    import shutil

    import torch

    from explore_env.planners.policy import DEFAULT_CHECKPOINT

    ck = tmp_path / "mine.pt"
    shutil.copy(DEFAULT_CHECKPOINT, ck)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        n, rospy = node(planner="policy", checkpoint=str(ck), threads=2)
        assert n.explorer.planner.checkpoint == str(ck) and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    assert rospy.timer[1] == n._tick

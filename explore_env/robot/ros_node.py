"""A ROS 1 node around the online explorer: a SLAM map and the robot's pose in, exploration goals out.

    python -m explore_env.robot.ros_node                           # or the `explore-ros` command once installed
    python -m explore_env.robot.ros_node _planner:=fael _pose_source:=odom _decision_hz:=1.0

Subscribes to ``~map_topic`` (``nav_msgs/OccupancyGrid``, default ``/map``) and takes the robot's pose from tf
(``~map_frame`` -> ``~base_frame``) or from ``~odom_topic`` (``nav_msgs/Odometry``, read as a pose in the map's
frame). At ``~decision_hz`` it asks ``explore_env.robot.online.OnlineExplorer`` for the next goal and publishes it as
``geometry_msgs/PoseStamped`` on ``~goal_topic`` (default ``/move_base_simple/goal``, as move_base takes it,
facing along the route's last leg), the route to it as ``nav_msgs/Path`` on ``~path`` (for RViz), and
``std_msgs/String`` on ``~status`` ("exploring", or "done: <why>" once no reachable frontier is left).

Parameters (private, ``_name:=value`` on the command line or the parameter server):
``~planner`` (policy), ``~checkpoint`` (the shipped policy), ``~decision_hz`` (2.0), ``~robot_radius`` (0.25),
``~sensor_range`` (40.0), ``~pose_source`` (tf | odom), ``~map_topic``, ``~odom_topic`` (/odom), ``~goal_topic``,
``~map_frame`` (the map message's frame, else map), ``~base_frame`` (base_link), ``~threads`` (1).

ROS itself is not a dependency of the package: Debian ships ROS 1 (``apt-get install python3-rospy
python3-rosmaster python3-nav-msgs python3-geometry-msgs python3-tf2-ros``); a virtual environment sees them through a ``.pth`` file appended after its
own packages (``import_rospy`` says how).
"""

from __future__ import annotations

import math
import sys
import threading

#: where Debian puts ROS 1's Python packages
DEBIAN_ROS_PATH = "/usr/lib/python3/dist-packages"


def import_rospy():
    """rospy, or ImportError saying how to get it. Inside a virtual environment Debian's ROS packages are seen
    through a .pth file appended after the environment's own packages (so Debian's numpy never shadows the
    venv's): ``echo /usr/lib/python3/dist-packages > "$(python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/zz_ros.pth"``
    (README; ``.ci/run`` does it)."""
    try:
        import rospy

        return rospy
    except ImportError:
        raise ImportError(
            "rospy not found: install ROS 1 (Debian: apt-get install python3-rospy python3-rosmaster "
            "python3-nav-msgs python3-geometry-msgs python3-tf2-ros) and, inside a venv, make Debian's packages "
            f"visible after the venv's own: echo {DEBIAN_ROS_PATH} > <venv site-packages>/zz_ros.pth") from None


def yaw_of(q) -> float:
    """The yaw (rad, in [-pi, pi]) of a geometry_msgs/Quaternion (any object with x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_zw(yaw: float) -> tuple[float, float]:
    """(z, w) of the unit quaternion of a rotation by ``yaw`` about the vertical (x = y = 0)."""
    return math.sin(yaw / 2), math.cos(yaw / 2)


class ExplorerNode:
    def __init__(self, rospy):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import OccupancyGrid, Odometry
        from nav_msgs.msg import Path as PathMsg
        from std_msgs.msg import String

        from ..world.specs import ROBOT
        from .online import OnlineExplorer

        self.rospy = rospy
        self.PoseStamped, self.PathMsg, self.String = PoseStamped, PathMsg, String
        p = lambda name, default: rospy.get_param("~" + name, default)  # noqa: E731
        self.hz = float(p("decision_hz", ROBOT.decision_hz))
        self.pose_source = str(p("pose_source", "tf"))
        if self.pose_source not in ("tf", "odom"):
            raise ValueError(f"~pose_source must be tf or odom, got {self.pose_source!r}")
        self.map_frame_param = p("map_frame", "")
        self.base_frame = str(p("base_frame", "base_link"))
        checkpoint = p("checkpoint", "") or None
        self.explorer = OnlineExplorer(str(p("planner", "policy")), checkpoint,
                                       robot_radius_m=float(p("robot_radius", ROBOT.robot_radius_m)),
                                       sensor_range_m=float(p("sensor_range", ROBOT.sensor_range_m)),
                                       decision_hz=self.hz,
                                       threads=int(p("threads", 1)))
        self.lock = threading.Lock()
        self.map_msg = None
        self.odom_pose = None
        self.done_reason = ""
        self.goal_pub = rospy.Publisher(p("goal_topic", "/move_base_simple/goal"), PoseStamped, queue_size=1)
        self.path_pub = rospy.Publisher("~path", PathMsg, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher("~status", String, queue_size=1, latch=True)
        rospy.Subscriber(p("map_topic", "/map"), OccupancyGrid, self._on_map, queue_size=1)
        if self.pose_source == "odom":
            rospy.Subscriber(p("odom_topic", "/odom"), Odometry, self._on_odom, queue_size=1)
        else:
            import tf2_ros

            self.tf_buffer = tf2_ros.Buffer()
            self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.timer = rospy.Timer(rospy.Duration(1.0 / self.hz), self._tick)
        rospy.loginfo(f"explorer: {self.explorer.planner_name} at {self.hz} Hz, pose from {self.pose_source}")

    def _on_map(self, msg) -> None:
        with self.lock:
            self.map_msg = msg

    def _on_odom(self, msg) -> None:
        q = msg.pose.pose
        with self.lock:
            self.odom_pose = (q.position.x, q.position.y, yaw_of(q.orientation))

    def _map_frame(self, msg) -> str:
        return self.map_frame_param or msg.header.frame_id or "map"

    def _pose(self, frame):
        if self.pose_source == "odom":
            with self.lock:
                return self.odom_pose
        try:
            t = self.tf_buffer.lookup_transform(frame, self.base_frame, self.rospy.Time(0), self.rospy.Duration(0.05))
        except Exception as e:  # tf2's lookup, connectivity and extrapolation errors: no pose yet
            self.rospy.logwarn_throttle(5.0, f"explorer: no tf {frame} -> {self.base_frame} yet: {e}")
            return None
        tr = t.transform
        return (tr.translation.x, tr.translation.y, yaw_of(tr.rotation))

    def _tick(self, _event) -> None:
        rospy = self.rospy
        with self.lock:
            msg = self.map_msg
        if msg is None:
            return
        frame = self._map_frame(msg)
        pose = self._pose(frame)
        if pose is None:
            return
        info = msg.info
        o = info.origin
        try:
            goal = self.explorer.update(msg.data, info.resolution,
                                        (o.position.x, o.position.y, yaw_of(o.orientation)), pose,
                                        width=info.width, height=info.height)
        except ValueError as e:  # bad input leaves the explorer as it was: say why, try again next tick
            rospy.logwarn_throttle(2.0, f"explorer: {e}")
            return
        stamp = rospy.Time.now()
        if goal.done:
            if goal.reason != self.done_reason:
                rospy.loginfo(f"explorer: done: {goal.reason}")
                self.done_reason = goal.reason
            self.status_pub.publish(self.String(data=f"done: {goal.reason}"))
            return
        self.done_reason = ""
        route = goal.route
        path = self.PathMsg()
        path.header.frame_id, path.header.stamp = frame, stamp
        for k, (x, y) in enumerate(route):
            nxt = route[min(k + 1, len(route) - 1)]
            path.poses.append(self._pose_stamped(frame, stamp, x, y, math.atan2(nxt[1] - y, nxt[0] - x)))
        heading = math.atan2(route[-1][1] - route[-2][1], route[-1][0] - route[-2][0]) if len(route) > 1 else pose[2]
        self.goal_pub.publish(self._pose_stamped(frame, stamp, goal.x, goal.y, heading))
        self.path_pub.publish(path)
        self.status_pub.publish(self.String(data="exploring"))

    def _pose_stamped(self, frame, stamp, x, y, yaw):
        m = self.PoseStamped()
        m.header.frame_id, m.header.stamp = frame, stamp
        m.pose.position.x, m.pose.position.y = float(x), float(y)
        m.pose.orientation.z, m.pose.orientation.w = quaternion_zw(yaw)
        return m


def main(argv=None) -> None:
    try:
        rospy = import_rospy()
    except ImportError as e:
        raise SystemExit(f"explore-ros: {e}") from None
    rospy.init_node("explorer", argv=argv if argv is not None else sys.argv)
    try:
        ExplorerNode(rospy)
    except ValueError as e:
        raise SystemExit(f"explore-ros: {e}") from None
    rospy.spin()


if __name__ == "__main__":
    main()

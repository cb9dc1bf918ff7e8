"""A ROS 1 node around the online explorer: a SLAM map and the robot's pose in, exploration goals out, through
move_base's action (results, goals given up on) or a goal topic.

    python -m explore_env.robot.ros_node                           # or the `explore-ros` command once installed
    python -m explore_env.robot.ros_node _planner:=fael _pose_source:=odom _decision_hz:=1.0
    roslaunch launch/explore.launch planner:=policy                # every parameter, with its default

In: ``~map_topic`` (``nav_msgs/OccupancyGrid``, /map) and its updates (``map_msgs/OccupancyGridUpdate`` on
``~map_updates_topic``, default the map topic + ``_updates``, as a costmap publishes them); the robot's pose from
tf (``~map_frame`` -> ``~base_frame``) or ``~odom_topic`` (``nav_msgs/Odometry``, read as a pose in the map frame).

Out, at ``~decision_hz``: the next goal (``explore_env.robot.online.OnlineExplorer``), facing along the route's
last leg, sent
- with ``~goal_mode`` action: as a ``move_base_msgs/MoveBaseAction`` goal to ``~move_base_action`` (move_base).
  The next goal goes out when the last one succeeded, failed, or the planner's choice moved more than
  ``~goal_tolerance`` from it. A goal move_base aborts or rejects, or one the robot comes no closer to (by
  ``~min_progress``) for ``~progress_timeout`` s, is blacklisted: a disc of ``~blacklist_radius`` around it, in
  the map frame, that no later goal is chosen in (by the policy and the planners alike), forgotten when at least
  ``~blacklist_forget`` of the map around it changed;
- with ``~goal_mode`` topic: as ``geometry_msgs/PoseStamped`` on ``~goal_topic`` (/move_base_simple/goal), only
  when the choice moves more than the tolerance or every ``~resend_period`` s (0: never); the progress timeout
  blacklists as above;
- ``auto`` (the default): action when move_base's action server answers within ``~action_wait`` s, else topic
  (the log says which).
Also the route as ``nav_msgs/Path`` on ``~path``, ``~candidates`` (``visualization_msgs/MarkerArray``: the valid
goals, the chosen one, the blacklist; with ``~visualize``), and ``~status`` (``std_msgs/String``): what the node
is doing or waiting for, in plain words ("waiting for a map on /map", "waiting for a pose: ...", "pose stale:
...", "map refused: ...", "goal blacklisted: ...", "paused", "blocked: ...", "exploring: ...", "done: ...").

Control: ``~resume`` (``std_msgs/Bool``: false pauses, cancelling the goal; true resumes), ``~reset``
(``std_srvs/Trigger``: forget the map, the blacklist and the goal, start over); a new resolution or origin yaw
starts a new map by itself. With ``~return_to_init`` the robot is sent back to its first pose when done.

ROS itself is not a dependency of the package: Debian ships ROS 1 (``DEBIAN_PACKAGES``); a virtual environment
sees them through a ``.pth`` file appended after its own packages (``import_rospy`` says how).
"""

from __future__ import annotations

import math
import sys
import threading

import numpy as np

#: where Debian puts ROS 1's Python packages
DEBIAN_ROS_PATH = "/usr/lib/python3/dist-packages"
#: the Debian packages the node needs (``.ci/run`` and the README install them)
DEBIAN_PACKAGES = ("python3-rospy python3-rosmaster python3-nav-msgs python3-geometry-msgs python3-tf2-ros "
                   "python3-actionlib python3-move-base-msgs python3-map-msgs python3-visualization-msgs "
                   "python3-std-srvs")
#: every parameter with its default (the launch file lists the same; a test holds them equal)
PARAMS = dict(planner="policy", checkpoint="", decision_hz=2.0, robot_radius=0.25, sensor_range=40.0,
              pose_source="tf", map_topic="/map", map_updates_topic="", odom_topic="/odom",
              goal_topic="/move_base_simple/goal", map_frame="", base_frame="base_link", threads=1,
              goal_mode="auto", move_base_action="move_base", action_wait=5.0, goal_tolerance=1.0,
              progress_timeout=30.0, min_progress=0.2, resend_period=0.0, blacklist_radius=1.0,
              blacklist_forget=0.25, pose_timeout=2.0, visualize=True, return_to_init=False, status_period=1.0)
GOAL_MODES = ("auto", "action", "topic")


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
            f"rospy not found: install ROS 1 (Debian: apt-get install {DEBIAN_PACKAGES}) and, inside a venv, make "
            f"Debian's packages visible after the venv's own: echo {DEBIAN_ROS_PATH} > <venv site-packages>/zz_ros.pth"
        ) from None


def yaw_of(q) -> float:
    """The yaw (rad, in [-pi, pi]) of a geometry_msgs/Quaternion (any object with x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_zw(yaw: float) -> tuple[float, float]:
    """(z, w) of the unit quaternion of a rotation by ``yaw`` about the vertical (x = y = 0)."""
    return math.sin(yaw / 2), math.cos(yaw / 2)


def read_params(get) -> dict:
    """Every parameter through ``get(name, default)`` (rospy.get_param on "~name"), typed and checked: ValueError
    naming the parameter."""
    out = {}
    for name, default in PARAMS.items():
        v = get(name, default)
        try:
            if isinstance(default, bool):
                v = v if isinstance(v, bool) else str(v).lower() in ("1", "true", "yes")
            elif isinstance(default, (int, float)):
                v = type(default)(v)
                if not math.isfinite(v) or v < 0:
                    raise ValueError
            else:
                v = str(v)
        except (TypeError, ValueError):
            raise ValueError(f"~{name} must be a non-negative {type(default).__name__}, got {v!r}") from None
        out[name] = v
    if out["pose_source"] not in ("tf", "odom"):
        raise ValueError(f"~pose_source must be tf or odom, got {out['pose_source']!r}")
    if out["goal_mode"] not in GOAL_MODES:
        raise ValueError(f"~goal_mode must be one of {', '.join(GOAL_MODES)}, got {out['goal_mode']!r}")
    if out["decision_hz"] <= 0:
        raise ValueError(f"~decision_hz must be positive, got {out['decision_hz']}")
    out["map_updates_topic"] = out["map_updates_topic"] or out["map_topic"] + "_updates"
    return out


class ExplorerNode:
    def __init__(self, rospy):
        from geometry_msgs.msg import Point, PoseStamped
        from map_msgs.msg import OccupancyGridUpdate
        from nav_msgs.msg import OccupancyGrid, Odometry
        from nav_msgs.msg import Path as PathMsg
        from std_msgs.msg import Bool, String
        from std_srvs.srv import Trigger, TriggerResponse
        from visualization_msgs.msg import Marker, MarkerArray

        from .goals import Blacklist, GoalKeeper, apply_map_update
        from .online import OnlineExplorer

        self.rospy = rospy
        self.PoseStamped, self.PathMsg, self.String = PoseStamped, PathMsg, String
        self.Marker, self.MarkerArray, self.TriggerResponse, self.Point = Marker, MarkerArray, TriggerResponse, Point
        self.apply_map_update = apply_map_update
        self.p = p = read_params(lambda name, default: rospy.get_param("~" + name, default))
        self.hz = p["decision_hz"]
        self.explorer = OnlineExplorer(p["planner"], p["checkpoint"] or None, robot_radius_m=p["robot_radius"],
                                       sensor_range_m=p["sensor_range"], decision_hz=self.hz, threads=p["threads"])
        self.blacklist = Blacklist(p["blacklist_radius"], p["blacklist_forget"])
        self.keeper = GoalKeeper(p["goal_tolerance"], p["progress_timeout"], p["min_progress"], p["resend_period"])
        self.lock = threading.Lock()  # the callbacks' data
        self.tick_lock = threading.RLock()  # a tick, the reset service and pausing never interleave
        self.grid = self.map_info = None  # the latest map: (height, width) int8 and (frame, res, origin)
        self.map_error = ""
        self.odom = None  # (x, y, yaw, receipt time)
        self.results = []  # (goal id, action state) from move_base, handled at the next tick
        self.paused = False
        self.done_reason = ""
        self.init_pose = None
        self.returning = None  # "sent" / "back" once the robot is sent to its first pose
        self.last_status, self.last_status_at = None, -math.inf
        self.sent = 0  # goals sent, for the log
        self.status_pub = rospy.Publisher("~status", String, queue_size=10, latch=True)
        self._say(f"waiting for a map on {p['map_topic']}", force=True)
        self.goal_pub = rospy.Publisher(p["goal_topic"], PoseStamped, queue_size=1)
        self.path_pub = rospy.Publisher("~path", PathMsg, queue_size=1, latch=True)
        self.marker_pub = rospy.Publisher("~candidates", MarkerArray, queue_size=1, latch=True)
        rospy.Subscriber(p["map_topic"], OccupancyGrid, self._on_map, queue_size=1)
        rospy.Subscriber(p["map_updates_topic"], OccupancyGridUpdate, self._on_map_update, queue_size=50)
        rospy.Subscriber("~resume", Bool, self._on_resume, queue_size=1)
        rospy.Service("~reset", Trigger, self._on_reset)
        if p["pose_source"] == "odom":
            rospy.Subscriber(p["odom_topic"], Odometry, self._on_odom, queue_size=1)
        else:
            import tf2_ros

            self.tf_buffer = tf2_ros.Buffer()
            self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.client, self.mode = None, "topic"
        if p["goal_mode"] != "topic":
            import actionlib
            from actionlib_msgs.msg import GoalStatus
            from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal

            self.GoalStatus, self.MoveBaseGoal = GoalStatus, MoveBaseGoal
            self.client = actionlib.SimpleActionClient(p["move_base_action"], MoveBaseAction)
            if self.client.wait_for_server(rospy.Duration(p["action_wait"])):
                self.mode = "action"
                rospy.loginfo(f"explorer: goals go to move_base's action {self._action_name()}")
            elif p["goal_mode"] == "action":
                self.mode = "action"
                rospy.logwarn(f"explorer: no action server at {self._action_name()} yet: waiting for it")
            else:
                self.client = None
                rospy.loginfo(f"explorer: no move_base action server at {self._action_name()} within "
                              f"{p['action_wait']} s: goals go out on {p['goal_topic']} (no results)")
        self.timer = rospy.Timer(rospy.Duration(1.0 / self.hz), self._tick)
        rospy.loginfo(f"explorer: {self.explorer.planner_name} at {self.hz} Hz, pose from {p['pose_source']}, "
                      f"goals by {self.mode}")

    # ------------------------------------------------------------------ callbacks
    def _action_name(self) -> str:
        return self.rospy.resolve_name(self.p["move_base_action"])

    def _on_map(self, msg) -> None:
        data = np.asarray(msg.data, np.int8)
        w, h = int(msg.info.width), int(msg.info.height)
        o = msg.info.origin
        info = (msg.header.frame_id, float(msg.info.resolution), (o.position.x, o.position.y, yaw_of(o.orientation)))
        with self.lock:
            if w * h != data.size or w < 1 or h < 1:
                self.map_error = (f"the map message's size does not match its data: width {w} x height {h} = "
                                  f"{w * h} cells, data has {data.size}")
                return
            self.grid, self.map_info, self.map_error = data.reshape(h, w), info, ""

    def _on_map_update(self, msg) -> None:
        with self.lock:
            if self.grid is None:
                self.rospy.logwarn_throttle(5.0, "explorer: a map update before any map: ignored")
                return
            try:
                self.grid = self.apply_map_update(self.grid, msg.x, msg.y, msg.width, msg.height,
                                                  np.asarray(msg.data, np.int8))
            except ValueError as e:
                self.rospy.logwarn_throttle(5.0, f"explorer: {e}: ignored")

    def _on_odom(self, msg) -> None:
        q = msg.pose.pose
        with self.lock:
            self.odom = (q.position.x, q.position.y, yaw_of(q.orientation), self.rospy.get_time())

    def _on_result(self, goal_id: int, state: int) -> None:
        with self.lock:
            self.results.append((goal_id, state))

    def _on_resume(self, msg) -> None:
        with self.tick_lock:
            if self.paused == (not msg.data):
                return
            self.paused = not msg.data
            self.rospy.loginfo(f"explorer: {'paused' if self.paused else 'resumed'}")
            if self.paused:
                self._cancel()
                self._say(self._paused_text(), force=True)

    def _on_reset(self, _req):
        with self.tick_lock:
            n = len(self.blacklist)
            self._start_over()
            text = f"started over: the map, the goal and {n} blacklisted goals forgotten"
            self.rospy.loginfo(f"explorer: {text}")
            return self.TriggerResponse(success=True, message=text)

    def _start_over(self) -> None:
        self._cancel()
        self.explorer.reset()
        self.blacklist.clear()
        self.done_reason, self.init_pose, self.returning = "", None, None

    def _cancel(self) -> None:
        if self.keeper.active is not None and self.mode == "action" and self.client is not None:
            self.client.cancel_goal()
        self.keeper.clear()

    def _paused_text(self) -> str:
        return f"paused (resume: rostopic pub -1 {self.rospy.resolve_name('~resume')} std_msgs/Bool true)"

    # ------------------------------------------------------------------ status
    def _say(self, text: str, force: bool = False, warn: bool = False) -> None:
        """Publish the status when it changes, when forced, or every ~status_period s; warn: also a throttled
        log line."""
        now = self.rospy.get_time()
        if force or text != self.last_status or now - self.last_status_at >= self.p["status_period"]:
            self.status_pub.publish(self.String(data=text))
            self.last_status, self.last_status_at = text, now
        if warn:
            self.rospy.logwarn_throttle(5.0, f"explorer: {text}")

    # ------------------------------------------------------------------ the pose
    def _pose(self, frame, now):
        """((x, y, yaw), "") or (None, why)."""
        if self.p["pose_source"] == "odom":
            with self.lock:
                odom = self.odom
            if odom is None:
                return None, f"waiting for a pose on {self.rospy.resolve_name(self.p['odom_topic'])}"
            pose, age, src = odom[:3], now - odom[3], "odometry"
        else:
            try:
                t = self.tf_buffer.lookup_transform(frame, self.p["base_frame"], self.rospy.Time(0),
                                                    self.rospy.Duration(0.05))
            except Exception as e:  # tf2's lookup, connectivity and extrapolation errors: no pose yet
                return None, f"waiting for a pose: no tf {frame} -> {self.p['base_frame']}: {e}"
            tr = t.transform
            pose = (tr.translation.x, tr.translation.y, yaw_of(tr.rotation))
            stamp = t.header.stamp.to_sec()
            age, src = (now - stamp if stamp > 0 else 0.0), f"tf {frame} -> {self.p['base_frame']}"
        if not all(math.isfinite(v) for v in pose):
            return None, f"pose refused: not finite ({pose[0]}, {pose[1]}, yaw {pose[2]}) from {src}"
        if self.p["pose_timeout"] > 0 and age > self.p["pose_timeout"]:
            return None, (f"pose stale: the last pose from {src} is {age:.0f} s old "
                          f"(~pose_timeout {self.p['pose_timeout']})")
        return pose, ""

    # ------------------------------------------------------------------ the decision
    def _tick(self, _event) -> None:
        with self.tick_lock:
            self._decide()

    def _decide(self) -> None:
        rospy = self.rospy
        now = rospy.get_time()
        with self.lock:
            grid, info, map_error = self.grid, self.map_info, self.map_error
            results, self.results = self.results, []
        for goal_id, state in results:
            self._handle_result(goal_id, state)
        if self.paused:
            return self._say(self._paused_text())
        if map_error:
            return self._say(f"map refused: {map_error}", warn=True)
        if grid is None:
            return self._say(f"waiting for a map on {rospy.resolve_name(self.p['map_topic'])}")
        frame = self.p["map_frame"] or info[0] or "map"
        pose, why = self._pose(frame, now)
        if pose is None:
            self._cancel()
            return self._say(why, warn=True)
        if self.mode == "action" and not self.client.wait_for_server(rospy.Duration(0.001)):
            self.keeper.clear()
            return self._say(f"waiting for move_base's action server {self._action_name()}", warn=True)
        res, origin = info[1], info[2]
        ex = self.explorer
        if ex.res_m is not None and (not math.isclose(res, ex.res_m, rel_tol=1e-9) or
                                     abs(math.remainder(origin[2] - ex.yaw, 2 * math.pi)) > 1e-6):
            rospy.logwarn(f"explorer: the map's resolution or origin yaw changed ({ex.res_m} m, {ex.yaw:.3f} rad "
                          f"-> {res} m, {origin[2]:.3f} rad): starting a new map")
            self._start_over()
        if self.returning is None and self.keeper.active is not None and self.keeper.stalled(now, pose):
            self._give_up(f"no progress for {self.keeper.stalled_for(now):.0f} s (~progress_timeout "
                          f"{self.p['progress_timeout']})")
        try:
            goal = ex.update(grid, res, origin, pose, blacklist=self.blacklist.discs())
        except ValueError as e:  # bad input leaves the explorer as it was: say why, try again next tick
            what = "pose" if str(e).startswith(("pose", "the robot stands")) else "map"
            return self._say(f"{what} refused: {e}", warn=True)
        for e in self.blacklist.refresh(ex):
            rospy.loginfo(f"explorer: the map changed around ({e.x:.2f}, {e.y:.2f}): no longer blacklisted")
        if self.init_pose is None:
            self.init_pose = pose
        stamp = rospy.Time.now()
        if self.p["visualize"]:
            self._markers(frame, stamp, goal)
        if goal.done:
            return self._finish(goal, frame, stamp, pose, now)
        self.done_reason, self.returning = "", None
        if goal.blocked:
            self._cancel()
            return self._say(f"blocked: {goal.reason}; waiting for the map to change (or ~reset)", warn=True)
        route = goal.route
        heading = math.atan2(route[-1][1] - route[-2][1], route[-1][0] - route[-2][0]) if len(route) > 1 else pose[2]
        why = self.keeper.decide(now, (goal.x, goal.y))
        if why is not None:
            self._send(frame, stamp, goal.x, goal.y, heading, pose, now, same=why == "resend")
        path = self.PathMsg()  # the route from where the robot is now, every tick (RViz; a goal goes out far less)
        path.header.frame_id, path.header.stamp = frame, stamp
        for k, (x, y) in enumerate(route):
            nxt = route[min(k + 1, len(route) - 1)]
            path.poses.append(self._pose_stamped(frame, stamp, x, y, math.atan2(nxt[1] - y, nxt[0] - x)))
        self.path_pub.publish(path)
        n = len(self.blacklist)
        self._say(f"exploring: goal ({self.keeper.active[0]:.2f}, {self.keeper.active[1]:.2f})"
                  + (f"; {n} goal{'s' * (n != 1)} blacklisted" if n else ""))

    def _finish(self, goal, frame, stamp, pose, now) -> None:
        if goal.reason != self.done_reason:
            self.rospy.loginfo(f"explorer: done: {goal.reason}")
            self.done_reason = goal.reason
            if self.mode == "action" and self.returning is None:
                self._cancel()
        text = f"done: {goal.reason}"
        if self.p["return_to_init"] and self.init_pose is not None:
            x, y, yaw = self.init_pose
            if self.returning is None:
                self.keeper.clear()
                self._send(frame, stamp, x, y, yaw, pose, now)
                self.returning = "sent"
            elif self.returning == "sent" and math.hypot(pose[0] - x, pose[1] - y) <= self.p["goal_tolerance"]:
                self.returning = "back"
            text += ("; back at the start" if self.returning == "back" else
                     f"; returning to the start ({x:.2f}, {y:.2f})")
        self._say(text)

    def _handle_result(self, goal_id: int, state: int) -> None:
        S = self.GoalStatus
        goal = self.keeper.active
        if not self.keeper.finish(goal_id):
            return  # a late result for a goal replaced since: nothing to do
        if state == S.SUCCEEDED:
            if self.returning == "sent":
                self.returning = "back"
        elif state in (S.ABORTED, S.REJECTED):
            self.keeper.active = goal  # _give_up blacklists the tracked goal
            self._give_up(f"move_base {'aborted' if state == S.ABORTED else 'rejected'} it")
        elif state == S.LOST:
            self.rospy.logwarn("explorer: move_base lost the goal (its action server went away?)")

    def _give_up(self, why: str) -> None:
        x, y = self.keeper.active
        self._cancel()
        self.blacklist.add(x, y, why, self.explorer)
        self._say(f"goal blacklisted: ({x:.2f}, {y:.2f}): {why}", force=True, warn=True)

    def _send(self, frame, stamp, x, y, yaw, pose, now, same=False) -> None:
        ps = self._pose_stamped(frame, stamp, x, y, yaw)
        gid = self.keeper.sent(now, (x, y), pose, same=same)
        self.sent += 1
        if self.mode == "action":
            g = self.MoveBaseGoal(target_pose=ps)
            self.client.send_goal(g, done_cb=lambda state, _result, gid=gid: self._on_result(gid, state))
        else:
            self.goal_pub.publish(ps)

    def _pose_stamped(self, frame, stamp, x, y, yaw):
        m = self.PoseStamped()
        m.header.frame_id, m.header.stamp = frame, stamp
        m.pose.position.x, m.pose.position.y = float(x), float(y)
        m.pose.orientation.z, m.pose.orientation.w = quaternion_zw(yaw)
        return m

    def _markers(self, frame, stamp, goal) -> None:
        """~candidates: the valid goals (green), the chosen one (blue), the blacklist (red discs)."""
        M, Point = self.Marker, self.Point
        out = self.MarkerArray()
        clear = M(action=M.DELETEALL)
        clear.header.frame_id = frame
        out.markers.append(clear)

        def marker(ns, kind, points, rgba, scale):
            m = M(ns=ns, id=0, type=kind, action=M.ADD)
            m.header.frame_id, m.header.stamp = frame, stamp
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = scale
            m.scale.z = 0.05 if kind == M.SPHERE_LIST and ns == "blacklist" else scale
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in points]
            out.markers.append(m)

        marker("candidates", M.SPHERE_LIST, self.explorer.candidates_world(), (0.1, 0.8, 0.2, 0.9), 0.3)
        if not goal.done and not goal.blocked:
            marker("goal", M.SPHERE_LIST, [(goal.x, goal.y)], (0.1, 0.3, 1.0, 1.0), 0.6)
        if len(self.blacklist):
            marker("blacklist", M.SPHERE_LIST, [(e.x, e.y) for e in self.blacklist.entries], (1.0, 0.1, 0.1, 0.4),
                   2 * self.blacklist.radius_m)
        self.marker_pub.publish(out)


def main(argv=None) -> None:
    try:
        rospy = import_rospy()
    except ImportError as e:
        raise SystemExit(f"explore-ros: {e}") from None
    rospy.init_node("explorer", argv=argv if argv is not None else sys.argv)
    from ..training.checkpoint import CheckpointError

    try:
        ExplorerNode(rospy)
    except (ValueError, CheckpointError, OSError) as e:
        raise SystemExit(f"explore-ros: {e}") from None
    rospy.spin()


if __name__ == "__main__":
    main()

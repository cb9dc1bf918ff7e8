"""The robot side of the ROS node's move_base tests, run as its own process: a simulated robot (tests/sim_robot.py)
with a fake move_base (``actionlib.SimpleActionServer`` on /move_base, ``move_base_msgs/MoveBaseAction``) that
plans on the true map and drives the robot there, and records what the node did as JSON.

    python -m tests.ros_move_base_robot OUT.json explore SCENE SEED SIDE_M RANGE_M TIMEOUT_S
    python -m tests.ros_move_base_robot OUT.json controls SCENE SEED SIDE_M RANGE_M TIMEOUT_S
    python -m tests.ros_move_base_robot OUT.json server_gone SCENE SEED SIDE_M RANGE_M TIMEOUT_S
    python -m tests.ros_move_base_robot READY_FILE server                    (a move_base alone, that never moves)

explore: the map goes out once in full, then as ``map_msgs/OccupancyGridUpdate`` blocks only; the fake move_base
makes a disc of 1.5 m around the first goal farther than 2 m from the robot unreachable (free in the map, as
behind a glass wall: it aborts goals there and plans around it), and runs until the node says done and, with
``return_to_init``, is back at the start.
controls: a move_base that accepts goals and never moves (the progress timeout), then, in turn, pause, resume,
a pose that stops, a NaN pose, a map update that does not fit, a new resolution and the reset service; the
status after each step is recorded.
server_gone: no move_base here; one runs in another process (``server``), which the test kills once the node
explores (this process writes OUT.json.exploring then) and starts again (OUT.json.gone once the status says so);
the statuses are recorded until the node explores again.
"""

import json
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from explore_env.robot.ros_node import import_rospy
from explore_env.world.maps import FREE, UNKNOWN
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot

WORLD = (-3.7, 5.2)  # the true map's corner in the map frame


class FakeMoveBase:
    """move_base on the true map: a goal is planned over the robot's reachable cells less the forbidden disc
    (aborted when it lies there or no path exists), driven (the main loop follows ``route``) and succeeds within
    0.3 m; ``stuck``: every goal is accepted and never driven."""

    def __init__(self, rospy, robot, lock, rec, stuck=False):
        import actionlib
        from move_base_msgs.msg import MoveBaseAction

        self.rospy, self.robot, self.lock, self.rec, self.stuck = rospy, robot, lock, rec, stuck
        self.route = None
        self.forbidden = None  # (x, y, r), map frame
        self.server = actionlib.SimpleActionServer("move_base", MoveBaseAction, execute_cb=self.execute,
                                                   auto_start=False)
        self.server.start()

    def allowed(self) -> np.ndarray:
        ok = self.robot.reach.copy()
        if self.forbidden is not None:
            x, y, r = self.forbidden
            rows, cols = np.indices(ok.shape)
            cx, cy = (cols + 0.5) * self.robot.res + WORLD[0], (rows + 0.5) * self.robot.res + WORLD[1]
            ok &= np.hypot(cx - x, cy - y) > r
        return ok

    def plan(self, tx, ty):
        from skimage.graph import route_through_array

        res = self.robot.res
        ok = self.allowed()
        r, c = int((ty - WORLD[1]) // res), int((tx - WORLD[0]) // res)
        k = int(math.ceil(0.5 / res))
        rows, cols = np.nonzero(ok[max(r - k, 0):r + k + 1, max(c - k, 0):c + k + 1])
        if not len(rows):
            return None
        j = int(np.argmin((rows + max(r - k, 0) - r) ** 2 + (cols + max(c - k, 0) - c) ** 2))
        goal = (int(rows[j] + max(r - k, 0)), int(cols[j] + max(c - k, 0)))
        x, y = self.robot.pos
        start = (int(y // res), int(x // res))
        if not ok[start]:
            ok[start] = True
        try:
            cells, _ = route_through_array(np.where(ok, 1.0, np.inf), start, goal, fully_connected=True,
                                           geometric=True)
        except ValueError:
            return None
        pts = (np.asarray(cells, np.float64)[:, ::-1] + 0.5) * res + np.asarray(WORLD)
        return np.concatenate([pts, [[tx, ty]]])

    def execute(self, goal):
        p = goal.target_pose.pose.position
        tx, ty = p.x, p.y
        with self.lock:
            self.rec["server_goals"].append([tx, ty])
            x, y, _ = self.robot.pose()
            if not self.stuck and self.forbidden is None and math.hypot(tx - x, ty - y) > 2.0:
                self.forbidden = (tx, ty, 1.5)
                self.rec["forbidden"] = list(self.forbidden)
            inside = self.forbidden is not None and math.hypot(tx - self.forbidden[0], ty - self.forbidden[1]) <= \
                self.forbidden[2]
            route = None if self.stuck or inside else self.plan(tx, ty)
        if self.stuck:
            while not self.server.is_preempt_requested() and not self.rospy.is_shutdown():
                time.sleep(0.02)
            with self.lock:
                self.rec["preempted"] += 1
            return self.server.set_preempted()
        if route is None:
            with self.lock:
                self.rec["aborted"] += 1
                self.rec["aborted_inside"] += int(inside)
            return self.server.set_aborted(text="no path to the goal")
        with self.lock:
            self.route = route
        end = time.time() + 60
        while time.time() < end and not self.rospy.is_shutdown():
            if self.server.is_preempt_requested():
                with self.lock:
                    self.route = None
                    self.rec["preempted"] += 1
                return self.server.set_preempted()
            with self.lock:
                x, y, _ = self.robot.pose()
            if math.hypot(tx - x, ty - y) <= 0.3:
                with self.lock:
                    self.route = None
                    self.rec["succeeded"] += 1
                return self.server.set_succeeded()
            time.sleep(0.02)
        with self.lock:
            self.route = None
            self.rec["aborted"] += 1
        self.server.set_aborted(text="timed out")


def grid_message(OccupancyGrid, rospy, grid, res):
    m = OccupancyGrid()
    m.header.frame_id, m.header.stamp = "map", rospy.Time.now()
    m.info.resolution, m.info.width, m.info.height = res, grid.shape[1], grid.shape[0]
    m.info.origin.position.x, m.info.origin.position.y = WORLD
    m.info.origin.orientation.w = 1.0
    m.data = grid.ravel().tolist()
    return m


def serve(ready: str) -> None:
    """A move_base that accepts every goal and never finishes one (until cancelled)."""
    rospy = import_rospy()
    import actionlib
    from move_base_msgs.msg import MoveBaseAction

    rospy.init_node("fake_move_base")

    def execute(_goal):
        while not server.is_preempt_requested() and not rospy.is_shutdown():
            time.sleep(0.02)
        server.set_preempted()

    server = actionlib.SimpleActionServer("move_base", MoveBaseAction, execute_cb=execute, auto_start=False)
    server.start()
    Path(ready).write_text("up")
    rospy.spin()


def main():
    if sys.argv[2] == "server":
        return serve(sys.argv[1])
    out, scenario, scene, seed, side, rng, timeout = sys.argv[1:8]
    rospy = import_rospy()
    from map_msgs.msg import OccupancyGridUpdate
    from nav_msgs.msg import OccupancyGrid, Odometry
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import MarkerArray

    rospy.init_node("sim_robot", disable_signals=True)
    gm = make_scene(scene, int(seed), width_m=float(side), height_m=float(side), res_m=0.2)
    robot = SimRobot(gm, sensor_range_m=float(rng), seed=int(seed), world_origin=WORLD, crop=False)
    start = robot.pose()
    lock = threading.Lock()
    rec = dict(statuses=[], server_goals=[], aborted=0, aborted_inside=0, succeeded=0, preempted=0, updates=0,
               marker_ns=[], forbidden=None, steps={})
    move_base = None if scenario == "server_gone" else FakeMoveBase(rospy, robot, lock, rec,
                                                                    stuck=scenario == "controls")
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    upd_pub = rospy.Publisher("/map_updates", OccupancyGridUpdate, queue_size=10)
    odom_pub = rospy.Publisher("/odom", Odometry, queue_size=1)
    resume_pub = rospy.Publisher("/explorer/resume", Bool, queue_size=1, latch=True)
    last = {"grid": None, "status": ""}

    def on_status(msg):
        with lock:
            last["status"] = msg.data
            if not rec["statuses"] or rec["statuses"][-1] != msg.data:
                rec["statuses"].append(msg.data)

    def on_markers(msg):
        with lock:
            for m in msg.markers:
                if m.ns and m.ns not in rec["marker_ns"]:
                    rec["marker_ns"].append(m.ns)

    rospy.Subscriber("/explorer/status", String, on_status)
    rospy.Subscriber("/explorer/candidates", MarkerArray, on_markers)

    def odom(pose=None):
        x, y, yaw = robot.pose() if pose is None else pose
        o = Odometry()
        o.header.frame_id, o.header.stamp = "map", rospy.Time.now()
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        odom_pub.publish(o)

    def publish_map():
        """The first map in full, then only the block that changed."""
        grid = np.where(robot.belief == UNKNOWN, -1, np.where(robot.belief == FREE, 0, 100)).astype(np.int8)
        if last["grid"] is None:
            map_pub.publish(grid_message(OccupancyGrid, rospy, grid, robot.res))
        else:
            rows, cols = np.nonzero(grid != last["grid"])
            if len(rows):
                r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
                u = OccupancyGridUpdate()
                u.header.frame_id, u.header.stamp = "map", rospy.Time.now()
                u.x, u.y, u.width, u.height = int(c0), int(r0), int(c1 - c0), int(r1 - r0)
                u.data = grid[r0:r1, c0:c1].ravel().tolist()
                upd_pub.publish(u)
                rec["updates"] += 1
        last["grid"] = grid

    def wait_status(prefix, seconds, feed=True):
        """The first status since this call (or the current one) that starts with ``prefix``, within ``seconds``;
        else the last. Every status received is looked at, so one that lasted a single decision is not missed."""
        with lock:
            start = max(0, len(rec["statuses"]) - 1)
        end = time.time() + seconds
        while time.time() < end:
            with lock:
                hit = next((s for s in rec["statuses"][start:] if s.startswith(prefix)), None)
            if hit is not None:
                return hit
            if feed:
                odom()
            time.sleep(0.05)
        with lock:
            return last["status"]

    end = time.time() + float(timeout)
    if scenario == "explore":
        while time.time() < end and not rospy.is_shutdown():
            with lock:
                route = move_base.route
                s = last["status"]
            if s.startswith("done") and ("back at the start" in s or "returning" not in s):
                break
            if route is not None:
                d = np.hypot(*(route - np.asarray(robot.pose()[:2])).T)
                with lock:
                    robot.follow(route[int(np.argmin(d)):])
            publish_map()
            odom()
            time.sleep(0.05)
        rec["back_m"] = math.hypot(robot.pose()[0] - start[0], robot.pose()[1] - start[1])
    elif scenario == "server_gone":
        steps = rec["steps"]
        publish_map()
        steps["exploring"] = wait_status("exploring", 60.0)
        Path(out + ".exploring").write_text("")
        steps["gone"] = wait_status("waiting for move_base's action server", 30.0)
        Path(out + ".gone").write_text("")
        steps["back"] = wait_status("exploring", 60.0)
    else:
        steps = rec["steps"]
        # the waits are upper bounds (each returns when its status comes): generous, for a loaded machine
        steps["no map"] = wait_status("waiting for a map", 60.0, feed=False)  # the node may still be starting
        publish_map()
        steps["no pose"] = wait_status("waiting for a pose", 15.0, feed=False)
        steps["stuck"] = wait_status("goal blacklisted", 30.0)
        resume_pub.publish(Bool(data=False))
        steps["paused"] = wait_status("paused", 10.0)
        resume_pub.publish(Bool(data=True))
        steps["resumed"] = wait_status("exploring", 10.0)
        steps["stale"] = wait_status("pose stale", 10.0, feed=False)
        odom((float("nan"), 1.0, 0.0))
        steps["nan"] = wait_status("pose refused", 10.0, feed=False)
        u = OccupancyGridUpdate(x=10_000, y=0, width=2, height=2, data=[0, 0, 0, 0])
        u.header.frame_id = "map"
        upd_pub.publish(u)
        steps["bad update"] = wait_status("exploring", 10.0)
        coarse = np.where(robot.belief[::2, ::2] == UNKNOWN, -1, np.where(robot.belief[::2, ::2] == FREE, 0, 100))
        map_pub.publish(grid_message(OccupancyGrid, rospy, coarse.astype(np.int8), 2 * robot.res))
        time.sleep(1.0)
        steps["new resolution"] = wait_status("exploring", 10.0)
        rospy.wait_for_service("/explorer/reset", timeout=30.0)
        r = rospy.ServiceProxy("/explorer/reset", Trigger)()
        steps["reset"] = [bool(r.success), r.message]
        steps["after reset"] = wait_status("exploring", 10.0)
    with lock:
        rec.update(coverage=robot.coverage(), distance_m=robot.distance_m, final=last["status"])
        Path(out).write_text(json.dumps(rec))
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main()

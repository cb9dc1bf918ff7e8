"""The robot side of the ROS node's test, run as its own process (one ROS node a process): a simulated robot
(tests/sim_robot.py) that publishes its growing map on /map and its pose (Odometry on /odom, or tf map ->
base_link), drives one decision period along every route the explorer publishes, and writes what happened as
JSON when the map is explored, the explorer says done, or time is up.

    python -m tests.ros_sim_robot OUT.json POSE_SOURCE SCENE SEED SIDE_M RANGE_M TIMEOUT_S   (from the checkout)
"""

import json
import math
import sys
import threading
import time
from pathlib import Path

from explore_env.robot.ros_node import import_rospy
from explore_env.world.scenes import make_scene
from tests.sim_robot import SimRobot


def main():
    out, pose_source, scene, seed, side, rng, timeout = sys.argv[1:8]
    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, TransformStamped
    from nav_msgs.msg import OccupancyGrid, Odometry
    from nav_msgs.msg import Path as PathMsg
    from std_msgs.msg import String

    rospy.init_node("sim_robot", disable_signals=True)
    gm = make_scene(scene, int(seed), width_m=float(side), height_m=float(side), res_m=0.2)
    robot = SimRobot(gm, sensor_range_m=float(rng), seed=int(seed), world_origin=(-3.7, 5.2), crop=True)
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    odom_pub = rospy.Publisher("/odom", Odometry, queue_size=1)
    if pose_source == "tf":
        import tf2_ros

        tf_pub = tf2_ros.TransformBroadcaster()
    lock = threading.Lock()
    rec = dict(goals=0, paths=0, status="", coverage=robot.coverage(), frames=set(), goal_xy=[])
    pending = []

    def publish():
        grid, res, origin = robot.map_message()
        m = OccupancyGrid()
        m.header.frame_id, m.header.stamp = "map", rospy.Time.now()
        m.info.resolution, m.info.width, m.info.height = res, grid.shape[1], grid.shape[0]
        m.info.origin.position.x, m.info.origin.position.y = origin[0], origin[1]
        m.info.origin.orientation.w = 1.0
        m.data = grid.ravel().tolist()
        x, y, yaw = robot.pose()
        if pose_source == "tf":
            t = TransformStamped()
            t.header.frame_id, t.header.stamp, t.child_frame_id = "map", rospy.Time.now(), "base_link"
            t.transform.translation.x, t.transform.translation.y = x, y
            t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            tf_pub.sendTransform(t)
        else:
            o = Odometry()
            o.header.frame_id, o.header.stamp = "map", rospy.Time.now()
            o.pose.pose.position.x, o.pose.pose.position.y = x, y
            o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            odom_pub.publish(o)
        map_pub.publish(m)

    def on_goal(msg):
        with lock:
            rec["goals"] += 1
            rec["frames"].add(msg.header.frame_id)
            rec["goal_xy"].append([msg.pose.position.x, msg.pose.position.y])

    def on_path(msg):
        with lock:
            rec["paths"] += 1
            pending.append([(p.pose.position.x, p.pose.position.y) for p in msg.poses])

    def on_status(msg):
        with lock:
            rec["status"] = msg.data

    rospy.Subscriber("/move_base_simple/goal", PoseStamped, on_goal)
    rospy.Subscriber("/explorer/path", PathMsg, on_path)
    rospy.Subscriber("/explorer/status", String, on_status)
    end = time.time() + float(timeout)
    while time.time() < end and not rospy.is_shutdown():
        with lock:
            route = pending[-1] if pending else None
            pending.clear()
            done = rec["status"].startswith("done")
        if robot.coverage() >= 0.95 or done:
            break
        if route is not None:
            robot.follow(route)
        publish()
        time.sleep(0.05)
    rec.update(coverage=robot.coverage(), distance_m=robot.distance_m, frames=sorted(rec["frames"]))
    Path(out).write_text(json.dumps(rec))
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main()

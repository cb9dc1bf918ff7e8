"""The ROS node (explore_env.robot.ros_node) against a real ROS 1 master on 127.0.0.1: a simulated robot in its own
process publishes a growing map and its pose and drives along the routes the node publishes, until the map is
explored, through ROS messages alone. Skipped, with the reason, where ROS 1 is not installed (failed in CI instead)."""

import importlib.util
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from explore_env.robot.ros_node import DEBIAN_PACKAGES, import_rospy

ROOT = Path(__file__).resolve().parent.parent

def ros_missing() -> str:
    """What of Debian's ROS 1 the node and these tests need is missing ("" when nothing is)."""
    try:
        import_rospy()
    except ImportError as e:
        return str(e)
    missing = [m for m in ("actionlib", "move_base_msgs", "map_msgs", "visualization_msgs", "std_srvs", "tf2_ros",
                           "nav_msgs") if importlib.util.find_spec(m) is None]
    missing += [tool for tool in ("rosmaster", "roslaunch", "rostopic", "rosparam") if shutil.which(tool) is None]
    return f"missing {', '.join(missing)} (apt-get install {DEBIAN_PACKAGES} python3-rostopic python3-rosparam " \
        "python3-roslaunch)" if missing else ""


WHY = ros_missing()
HAVE_ROS = not WHY

# a developer's machine without ROS skips these with the reason; CI (EXPLORE_REQUIRE_ROS=1, set by .ci/run) fails
REQUIRE_ROS = os.environ.get("EXPLORE_REQUIRE_ROS") == "1"
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not HAVE_ROS and not REQUIRE_ROS, reason=f"ROS 1 is not installed: {WHY}")]


def test_ros_is_installed_where_it_is_required():
    assert HAVE_ROS, f"EXPLORE_REQUIRE_ROS=1 but ROS 1 is not usable: {WHY}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def master(tmp_path):
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp_path / "ros_home"), ROS_LOG_DIR=str(tmp_path / "ros_log"))
    env.pop("ROS_HOSTNAME", None)
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 30
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            break
        except OSError:
            if proc.poll() is not None:
                pytest.fail(f"rosmaster exited: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail("rosmaster did not open its port within 30 s")
    yield env
    proc.terminate()
    proc.wait(timeout=10)


@pytest.mark.parametrize("planner, pose_source, scene", [("policy", "odom", "pillars"), ("fael", "tf", "maze")])
def test_the_node_explores_a_map_through_ros_messages_alone(master, tmp_path, planner, pose_source, scene):
    rec, log = run_node(master, tmp_path, [f"_planner:={planner}", f"_pose_source:={pose_source}",
                                           "_sensor_range:=8.0", "_decision_hz:=5.0"],
                        "tests.ros_sim_robot", [pose_source, scene, "2", "20", "8.0", "150"], timeout_s=240)
    assert rec["coverage"] >= 0.95, (rec, log[-3000:])
    assert rec["goals"] >= 5 and rec["paths"] >= 5 and rec["frames"] == ["map"]
    assert rec["distance_m"] > 10.0
    g = rec["goal_xy"]  # a goal goes out when it changes, not every decision (the node decides 5 times a second)
    assert all(math.dist(a, b) > 1.0 for a, b in zip(g, g[1:])), g
    assert rec["paths"] > rec["goals"]  # the route goes out every decision


def start_node(master, params):
    return subprocess.Popen([sys.executable, "-m", "explore_env.robot.ros_node", *params], cwd=ROOT, env=master,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def stop_node(node) -> str:
    """Stop the node; its log."""
    node.terminate()
    try:
        return node.communicate(timeout=15)[0].decode(errors="replace")
    except subprocess.TimeoutExpired:
        node.kill()
        return node.communicate()[0].decode(errors="replace")


def run_node(master, tmp_path, params, robot_module, robot_args, timeout_s):
    """The node with ``params`` beside the robot process ``python -m robot_module OUT.json *robot_args``: (the
    robot's record, the node's log)."""
    node = start_node(master, params)
    out = tmp_path / "robot.json"
    try:
        robot = subprocess.run([sys.executable, "-m", robot_module, str(out), *robot_args], cwd=ROOT, env=master,
                               capture_output=True, text=True, timeout=timeout_s)
    finally:
        log = stop_node(node)
    assert robot.returncode == 0, robot.stderr[-3000:] + "\nnode:\n" + log[-3000:]
    return json.loads(out.read_text()), log


def run_move_base(master, tmp_path, params, scenario, timeout_s):
    """The node beside tests/ros_move_base_robot.py's ``scenario`` (20 m Pillars, seed 3, an 8 m LiDAR)."""
    return run_node(master, tmp_path, params, "tests.ros_move_base_robot",
                    [scenario, "pillars", "3", "20", "8.0", str(timeout_s)], timeout_s + 60)


def test_through_move_base_the_node_gives_up_on_goals_it_cannot_reach_and_still_ends_done(master, tmp_path):
    rec, log = run_move_base(master, tmp_path, ["_planner:=fael", "_pose_source:=odom", "_goal_mode:=action",
                                           "_sensor_range:=8.0", "_decision_hz:=5.0", "_return_to_init:=true",
                                           "_progress_timeout:=15.0"], "explore", 150)
    why = (rec, log[-3000:])
    assert "goals go to move_base's action" in log, why
    assert rec["final"].startswith("done: no reachable frontier is left") and "back at the start" in rec["final"], why
    assert rec["back_m"] <= 1.0 and rec["coverage"] >= 0.95, why
    # the goal inside the region move_base cannot enter was aborted, blacklisted, and never sent again
    assert rec["forbidden"] is not None and rec["aborted_inside"] == 1, why
    assert any(s.startswith("goal blacklisted") and "move_base aborted it" in s for s in rec["statuses"]), why
    fx, fy, fr = rec["forbidden"]
    inside = [g for g in rec["server_goals"] if (g[0] - fx) ** 2 + (g[1] - fy) ** 2 <= fr ** 2]
    assert len(inside) <= 2, why  # the first, and at most one beside it outside the blacklist's 1 m disc
    goals = rec["server_goals"]
    assert len(goals) >= 5 and rec["succeeded"] >= 3, why
    assert all(a != b for a, b in zip(goals, goals[1:])), why  # no goal sent twice in a row
    assert rec["updates"] >= 5, why  # after the first map, the map came as updates alone
    assert {"candidates", "goal", "blacklist"} <= set(rec["marker_ns"]), why


def test_the_node_says_what_it_waits_for_and_obeys_pause_resume_reset_and_new_maps(master, tmp_path):
    rec, log = run_move_base(master, tmp_path, ["_planner:=fael", "_pose_source:=odom", "_goal_mode:=action",
                                           "_sensor_range:=8.0", "_decision_hz:=5.0", "_progress_timeout:=2.0",
                                           "_pose_timeout:=1.0"], "controls", 240)
    s = rec["steps"]
    why = (rec, log[-4000:])
    assert s["no map"] == "waiting for a map on /map", why
    assert s["no pose"] == "waiting for a pose on /odom", why
    assert s["stuck"].startswith("goal blacklisted") and "no progress for" in s["stuck"], why
    assert s["paused"].startswith("paused (resume: rostopic pub -1 /explorer/resume std_msgs/Bool true)"), why
    assert rec["preempted"] >= 2, why  # the stuck goal was cancelled, and so was the goal the pause stopped
    assert s["resumed"].startswith("exploring"), why
    assert s["stale"].startswith("pose stale: the last pose from odometry is"), why
    assert s["nan"].startswith("pose refused: not finite (nan"), why
    assert s["bad update"].startswith("exploring") and "does not fit the 100 x 100 map: ignored" in log, why
    assert "starting a new map" in log and s["new resolution"].startswith("exploring"), why
    ok, message = s["reset"]
    assert ok and "blacklisted goals forgotten" in message and s["after reset"].startswith("exploring"), why
    assert "Traceback" not in log, why


def test_a_checkpoint_that_does_not_exist_ends_the_node_with_one_line(master):
    r = subprocess.run([sys.executable, "-m", "explore_env.robot.ros_node", "_checkpoint:=/nonexistent.pt"],
                       cwd=ROOT, env=master, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "explore-ros: checkpoint '/nonexistent.pt' does not exist" in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr + r.stdout


def test_the_launch_file_starts_the_node(master, tmp_path):
    env = dict(master, ROS_PACKAGE_PATH=f"{ROOT}:{master.get('ROS_PACKAGE_PATH', '')}")
    launch = subprocess.Popen(["roslaunch", str(ROOT / "launch" / "explore.launch"), f"python:={sys.executable}",
                               "planner:=fael", "goal_mode:=topic"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT)
    try:
        echo = subprocess.run(["rostopic", "echo", "-n", "1", "/explorer/status"], env=env, capture_output=True,
                              text=True, timeout=90)
        param = subprocess.run(["rosparam", "get", "/explorer/goal_tolerance"], env=env, capture_output=True,
                               text=True, timeout=30)
    finally:
        launch.terminate()
        log = launch.communicate(timeout=30)[0].decode(errors="replace")
    assert "waiting for a map on /map" in echo.stdout, (echo.stdout, echo.stderr, log[-3000:])
    assert param.stdout.strip() == "1.0", (param.stdout, param.stderr)


def test_a_move_base_that_goes_away_mid_goal_stops_the_goals_until_it_is_back(master, tmp_path):
    def server():
        ready = tmp_path / f"server{time.time()}"
        proc = subprocess.Popen([sys.executable, "-m", "tests.ros_move_base_robot", str(ready), "server"], cwd=ROOT,
                                env=master, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 60
        while not ready.exists() and time.time() < deadline:
            time.sleep(0.1)
        return proc

    def wait_for(path, proc):
        deadline = time.time() + 90
        while not path.exists() and time.time() < deadline and proc.poll() is None:
            time.sleep(0.1)

    first = server()
    out = tmp_path / "robot.json"
    node = start_node(master, ["_planner:=fael", "_pose_source:=odom", "_goal_mode:=action", "_sensor_range:=8.0",
                               "_decision_hz:=5.0"])
    robot = subprocess.Popen([sys.executable, "-m", "tests.ros_move_base_robot", str(out), "server_gone", "pillars",
                              "3", "20", "8.0", "120"], cwd=ROOT, env=master, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT)
    second = None
    try:
        wait_for(Path(str(out) + ".exploring"), robot)
        first.kill()  # mid-goal: this server never finishes a goal
        first.wait()
        wait_for(Path(str(out) + ".gone"), robot)
        second = server()
        robot_log = robot.communicate(timeout=120)[0].decode(errors="replace")
    finally:
        for p in (first, second, robot):
            if p is not None and p.poll() is None:
                p.kill()
        log = stop_node(node)
    assert robot.returncode == 0, robot_log[-3000:] + "\nnode:\n" + log[-3000:]
    s = json.loads(out.read_text())["steps"]
    why = (s, log[-3000:])
    assert s["exploring"].startswith("exploring") and "goals go to move_base's action" in log, why
    assert s["gone"] == "waiting for move_base's action server /move_base", why
    assert s["back"].startswith("exploring"), why
    assert "Traceback" not in log, why

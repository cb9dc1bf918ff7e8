"""The ROS node (explore_env.robot.ros_node) against a real ROS 1 master on 127.0.0.1: a simulated robot in its own
process publishes a growing map and its pose and drives along the routes the node publishes, until the map is
explored, through ROS messages alone. Skipped, with the reason, where ROS 1 is not installed."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from explore_env.robot.ros_node import import_rospy

ROOT = Path(__file__).resolve().parent.parent

try:
    import_rospy()
    HAVE_ROS = shutil.which("rosmaster") is not None
    WHY = "" if HAVE_ROS else "rosmaster not found (apt-get install python3-rosmaster)"
except ImportError as e:
    HAVE_ROS, WHY = False, str(e)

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
    node = subprocess.Popen([sys.executable, "-m", "explore_env.robot.ros_node", f"_planner:={planner}",
                             f"_pose_source:={pose_source}", "_sensor_range:=8.0", "_decision_hz:=5.0"],
                            cwd=ROOT, env=master, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    out = tmp_path / "robot.json"
    try:
        robot = subprocess.run([sys.executable, "-m", "tests.ros_sim_robot", str(out), pose_source,
                                scene, "2", "20", "8.0", "150"], cwd=ROOT, env=master, capture_output=True,
                               text=True, timeout=240)
    finally:
        node.terminate()
        try:
            log = node.communicate(timeout=15)[0].decode(errors="replace")
        except subprocess.TimeoutExpired:
            node.kill()
            log = node.communicate()[0].decode(errors="replace")
    assert robot.returncode == 0, robot.stderr[-3000:] + "\nnode:\n" + log[-3000:]
    rec = json.loads(out.read_text())
    assert rec["coverage"] >= 0.95, (rec, log[-3000:])
    assert rec["goals"] >= 5 and rec["paths"] >= 5 and rec["frames"] == ["map"]
    assert rec["distance_m"] > 10.0

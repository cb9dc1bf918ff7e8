<?xml version="1.0"?>
<!-- The explorer node with every parameter and its default (explore_env/robot/ros_node.py PARAMS; a test
     holds them equal).  roslaunch launch/explore.launch planner:=fael goal_mode:=action
     roslaunch finds this checkout with  export ROS_PACKAGE_PATH=$PWD:$ROS_PACKAGE_PATH ; the Python that runs the
     node needs the package installed (pip install -e .): python:=$PWD/.venv/bin/python -->
<launch>
  <arg name="python" default="python3" doc="the Python with explore_env installed (e.g. a venv's bin/python)"/>
  <arg name="planner" default="policy" doc="policy (a checkpoint) or nearest_frontier, fael, tare"/>
  <arg name="checkpoint" default="" doc="the policy's checkpoint (empty: the shipped one)"/>
  <arg name="decision_hz" default="2.0" doc="decisions per second"/>
  <arg name="robot_radius" default="0.25" doc="the robot's radius, m (where it fits)"/>
  <arg name="sensor_range" default="40.0" doc="the LiDAR's range, m"/>
  <arg name="pose_source" default="tf" doc="tf (map_frame -> base_frame) or odom (odom_topic, read in the map frame)"/>
  <arg name="map_topic" default="/map" doc="nav_msgs/OccupancyGrid in"/>
  <arg name="map_updates_topic" default="" doc="map_msgs/OccupancyGridUpdate in (empty: map_topic + _updates)"/>
  <arg name="odom_topic" default="/odom" doc="nav_msgs/Odometry in (pose_source odom)"/>
  <arg name="goal_topic" default="/move_base_simple/goal" doc="geometry_msgs/PoseStamped out (goal_mode topic)"/>
  <arg name="map_frame" default="" doc="the goals' frame (empty: the map message's)"/>
  <arg name="base_frame" default="base_link" doc="the robot's tf frame"/>
  <arg name="threads" default="1" doc="torch threads for the policy"/>
  <arg name="goal_mode" default="auto" doc="auto (action if move_base answers within action_wait s, else topic), action or topic"/>
  <arg name="move_base_action" default="move_base" doc="move_base's action namespace"/>
  <arg name="action_wait" default="5.0" doc="s to wait for the action server at start"/>
  <arg name="goal_tolerance" default="1.0" doc="m the choice must move before a new goal replaces the one being driven to"/>
  <arg name="progress_timeout" default="30.0" doc="s without coming min_progress closer before a goal is blacklisted (0: never)"/>
  <arg name="min_progress" default="0.2" doc="m that count as progress"/>
  <arg name="resend_period" default="0.0" doc="s between resends of an unchanged goal in topic mode (0: never)"/>
  <arg name="blacklist_radius" default="1.0" doc="m around a failed goal where no goal is chosen"/>
  <arg name="blacklist_forget" default="0.25" doc="the share of the map around a blacklisted goal that must change before it is forgotten"/>
  <arg name="pose_timeout" default="2.0" doc="s after which a pose counts as stale (0: never)"/>
  <arg name="visualize" default="true" doc="publish ~candidates markers for RViz"/>
  <arg name="return_to_init" default="false" doc="drive back to the first pose when done"/>
  <arg name="status_period" default="1.0" doc="s between repeats of an unchanged ~status"/>
  <node name="explorer" pkg="explore_env" type="explorer_node" launch-prefix="$(arg python)" output="screen">
    <param name="planner" type="str" value="$(arg planner)"/>
    <param name="checkpoint" type="str" value="$(arg checkpoint)"/>
    <param name="decision_hz" type="double" value="$(arg decision_hz)"/>
    <param name="robot_radius" type="double" value="$(arg robot_radius)"/>
    <param name="sensor_range" type="double" value="$(arg sensor_range)"/>
    <param name="pose_source" type="str" value="$(arg pose_source)"/>
    <param name="map_topic" type="str" value="$(arg map_topic)"/>
    <param name="map_updates_topic" type="str" value="$(arg map_updates_topic)"/>
    <param name="odom_topic" type="str" value="$(arg odom_topic)"/>
    <param name="goal_topic" type="str" value="$(arg goal_topic)"/>
    <param name="map_frame" type="str" value="$(arg map_frame)"/>
    <param name="base_frame" type="str" value="$(arg base_frame)"/>
    <param name="threads" type="int" value="$(arg threads)"/>
    <param name="goal_mode" type="str" value="$(arg goal_mode)"/>
    <param name="move_base_action" type="str" value="$(arg move_base_action)"/>
    <param name="action_wait" type="double" value="$(arg action_wait)"/>
    <param name="goal_tolerance" type="double" value="$(arg goal_tolerance)"/>
    <param name="progress_timeout" type="double" value="$(arg progress_timeout)"/>
    <param name="min_progress" type="double" value="$(arg min_progress)"/>
    <param name="resend_period" type="double" value="$(arg resend_period)"/>
    <param name="blacklist_radius" type="double" value="$(arg blacklist_radius)"/>
    <param name="blacklist_forget" type="double" value="$(arg blacklist_forget)"/>
    <param name="pose_timeout" type="double" value="$(arg pose_timeout)"/>
    <param name="visualize" type="bool" value="$(arg visualize)"/>
    <param name="return_to_init" type="bool" value="$(arg return_to_init)"/>
    <param name="status_period" type="double" value="$(arg status_period)"/>
  </node>
</launch>

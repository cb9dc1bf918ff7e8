<?xml version="1.0"?>
<!-- Lets roslaunch find the explorer node in this checkout (export ROS_PACKAGE_PATH=$PWD:$ROS_PACKAGE_PATH);
     the package itself is a Python package installed with pip, not built with catkin. -->
<package format="2">
  <name>explore_env</name>
  <version>0.1.0</version>
  <description>Learned robot exploration on heterogeneous topological graphs: the ROS 1 explorer node.</description>
  <maintainer email="explore-env@users.noreply.github.com">explore_env developers</maintainer>
  <license>MIT</license>
  <exec_depend>rospy</exec_depend>
</package>

"""The robot side: the explorer on a live map instead of the simulator.

In:  a SLAM occupancy grid (any origin, resolution and size, growing as it is mapped) and the robot's pose.
Out: the next exploration goal in the map's frame, chosen by a checkpoint or a classical planner on the same
     graph the simulator builds.

Modules: ``online`` (``OnlineExplorer``: map and pose in, goal out; no ROS needed), ``goals`` (the blacklist, when
goals go out and when one makes no progress, map updates; no ROS needed) and ``ros_node`` (a ROS 1 node around
them). Imports the env's decision pieces, the graph and the planners; nothing below imports this.
"""

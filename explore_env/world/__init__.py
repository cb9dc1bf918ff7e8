"""The world: the truth the robot explores, and the physics it meets there.

In:  a scene name and a seed, or a map file (PNG, PGM or a ROS ``map_server`` YAML).
Out: a ``GridMap`` (``maps``: a bool occupancy grid, its resolution, origin and start; the grid convention
     ``grid[row, col]``, ``row = y / res_m``, stated there once), and the two models of how a robot meets it:
     ``lidar.scan`` (the truth seen into a belief grid of UNKNOWN / FREE / OCCUPIED) and ``motion.drive``
     (a path driven at bounded speed and acceleration, sampled every ``sense_every_m``).

Modules: ``grid`` (the primitives every stage shares: the grid walk, metres to cells, the cell codes),
``occupancy`` (small operations on occupancy grids), ``maps`` (GridMap, its checks, complexity), ``scenes``
(the paper's three randomised scenes and the registry of every scene), ``floorplans`` with ``office`` and
``warehouse`` (furnished floor plans), ``caves``, ``mapio`` (map files in and out), ``lidar``, ``motion``.
Nothing here imports from the other stages.
"""

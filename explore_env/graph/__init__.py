"""The graph: a belief grid to the heterogeneous topological graph (paper sec. III-B).

In:  the belief (UNKNOWN / FREE / OCCUPIED cells, ``explore_env.world.grid``'s codes), its resolution and the
     robot's position.
Out: a ``HetGraph`` (``hetgraph``): node positions, types (frontier, border, skeleton, viewpoint, robot), their
     features, collision-free edges with their lengths, the graph's shortest paths from the robot, and the padded
     fixed-shape observation the network and the planners read.

The stages, in the order ``hetgraph.build_graph`` calls them: ``boundaries`` (frontier and border cells, thinned
into nodes), ``axis`` (the medial axis of the free space) and ``skeleton`` (its ESDF and skeleton nodes),
``viewpoints`` (candidate viewpoints and their gains), ``reach`` (where a robot of its radius can stand and go),
``edges`` (Delaunay edges that cross no occupied or unknown cell), ``bridges`` (polylines through every door the
robot fits), ``dijkstra`` (shortest paths over the result). Imports only from ``explore_env.world``.
"""

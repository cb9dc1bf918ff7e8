"""The planners: what chooses the next goal on a ``HetGraph``.

In:  the env (its graph, belief and, for the oracle alone, the true map) and its observation.
Out: a node index, the action the env takes.

Modules: ``classical`` (Table I's nearest-frontier, FAEL-like and TARE-like behind one ``Planner`` interface, and
their registry ``METHODS``), ``tours`` (the set covers and open tours they and the oracle share), ``oracle`` (the
tour that knows the map, Table I's reference, and ``TruthTeacher``, the training teacher), ``policy`` (a trained
checkpoint as a planner). Imports from ``explore_env.world`` and ``explore_env.graph`` only; the one seam upward
is ``policy``'s lazy import of the network from the script ``ppo_hetgraph.py``, where the design keeps it.
"""

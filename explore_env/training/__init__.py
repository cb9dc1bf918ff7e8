"""The training scripts' plumbing, apart from the env's stages.

In:  the scripts' Args, their network and optimiser, their vector envs.
Out: checkpoint files and runs that resume exactly; checks of a run's settings; torchrun's all-reduce and the
     NaN-guarded step; rank-0 logging.

Modules: ``checkpoint`` (atomic writes, validated reads; knows only files and dataclasses), ``resume`` (what a
``ppo_hetgraph.py`` checkpoint holds, what ``--resume`` takes from where, envs pickled by older versions and
older module paths), ``run`` (run checks, torchrun, the guarded step, logging). Used by ``ppo_hetgraph.py``,
``ppo_hetgraph_imitate.py`` and ``ppo_hetgraph_ablations.py``; the env never imports it.
"""

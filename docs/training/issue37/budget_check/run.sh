#!/bin/bash
# the "another 25 %" check: the paper's configuration, seed 1, at 12,800 decisions (10,240 x 1.25)
while pgrep -f "ppo_hetgraph_ablations.py --ablation all" >/dev/null; do sleep 30; done
cd /work/train37/budget && . /work/main/.venv/bin/activate
exec nice -n 19 python /work/train37/ppo_hetgraph.py --teacher-coef 0.0 --map-side-m 40 60 --res-m 0.4 --update-threads 1 \
  --save-every 5 --curriculum --encoder hybrid --graph hetero --action-mask viewpoint --exp-name paper_12800 --seed 1 \
  --total-timesteps 12800 --save-model --no-progress-bar

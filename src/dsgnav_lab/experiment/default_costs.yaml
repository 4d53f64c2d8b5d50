# CPU seconds per unit of work (a training step, an evaluation episode) that
# `dsgnav experiment --dry-run` uses for a kind of work until runs/.throughput.json holds
# a measured rate for it (dsgnav_lab.experiment.state.cost_per_unit). Each is a measurement
# with its date; re-measure with the command named beside it and update the number.
cost:
  train:gcn: 0.0005            # 1 / 2000 steps/s
  eval:random: 0.3
  eval:bump: 0.3
  eval:explorer: 0.75
  eval:oracle: 0.8
  eval:sweeper: 1.5
  eval:gcn: 0.5                # also the rate of a kind not listed here
  # the image baselines: end-to-end training steps/s of `dsgnav bench train --updates 2`
  # on the quiet 2-core machine, side by side (2026-12-19): the committed configs
  # (bfloat16 CNN, two torch threads, ~1.5 cores busy) RGB 158.4, RGB-D + Sem 98.7, ESDF
  # 607.8 steps/s, i.e. 53 min, 84 min and 14 min of wall per 5 x 10^5 steps; float32 on
  # one thread 72.6, 56.0 and 317.9 (2026-12-15, under other load: 45.5, 28.1, 204.7).
  # CPU seconds per step: 1.5 / (steps/s)
  train:rgb: 0.00946969696969697        # 1.5 / 158.4
  train:rgbd_sem: 0.015197568389057751  # 1.5 / 98.7
  train:esdf: 0.00246791707798618       # 1.5 / 607.8
  # batched evaluation (`ImagePolicy.act_group`, --num-envs 8), CPU-s per 400-step
  # episode, two at a time (2026-12-20: RGB 4.1, RGB-D + Sem 3.6; ESDF 1.4 alone)
  eval:rgb: 4.0
  eval:rgbd_sem: 3.6
  eval:esdf: 1.5
# kinds estimated from another kind's rate until measured: a GCN without the action layer
# pools every node, so nothing is pruned (its training steps/s were 0.66 x the proposed
# config's, the two measured side by side by `dsgnav bench train`, 2026-12-15)
relative:
  train:gcn_unpruned: [train:gcn, 1.5]
  eval:gcn_unpruned: [eval:gcn, 1.5]

# dsgnav experiment visuomotor_grid: the learning-rate grid of the three visuomotor
# baselines (issue 30, item 1), chosen on the validation offices gen-3000..gen-3009 only
# (10 episodes each, episode seed 0), never on office-5..7. Each method at learning rates
# 1e-5 (the paper's for RGB and RGB-D + Sem.), 1e-4 (the paper's for ESDF) and 3e-4, for
# 2.5 x 10^5 steps, training seed 0; the rest of each config (configs/baselines/*.yaml) as
# committed, except float32 and one torch thread per training, two trainings at a time:
# on this machine's CPU (AMD EPYC family 25, AVX2, no AVX-512) the committed configs'
# bfloat16 CNN is emulated, 13x slower than float32 (fwd + bwd of the 3-conv stack on 128
# frames: 2.39 s against 0.19 s); and a 2-thread training at nice 10 crawls whenever
# anything else runs (each parallel region waits for the preempted thread). The best rate
# per method is what docs/results/table1.md trains at 10^6 steps.
# Every training and report exported to models/visuomotor_grid/{run}/seed{seed}.
title: Visuomotor baselines, learning-rate grid (validation offices gen-3000..3009)
description: |
  One grid for the three visuomotor baselines (policy_node.atarinet: AtariNet CNN, linear
  512, pose, GRU 256) so that Table 1 compares tuned methods: learning rate 1e-5, 1e-4
  and 3e-4, each for 2.5 x 10^5 environment steps (a quarter of the paper's budget),
  training seed 0, everything else as in configs/baselines/{rgb,rgbd_sem,esdf}.yaml
  (batch 512, minibatch 128, 4 epochs), in float32 on one torch thread each (the
  committed configs' bfloat16 CNN is 13x slower than float32 on this CPU, which has no
  AVX-512). Every row: the 100 validation
  episodes (gen-3000..3009 x 10, episode seed 0, stochastic actions), the mean and its
  bootstrap CI; the random walk and the committed GCN beside them. One seed per cell:
  a rate wins only where its CI clears the others'; ties go to the paper's rate.

anchors:
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2

runs:
  esdf_lr1e5:
    config: configs/baselines/esdf.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.00001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  esdf_lr1e4:
    config: configs/baselines/esdf.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  esdf_lr3e4:
    config: configs/baselines/esdf.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0003}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgb_lr1e5:
    config: configs/baselines/rgb.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.00001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgb_lr1e4:
    config: configs/baselines/rgb.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgb_lr3e4:
    config: configs/baselines/rgb.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0003}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgbd_sem_lr1e5:
    config: configs/baselines/rgbd_sem.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.00001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgbd_sem_lr1e4:
    config: configs/baselines/rgbd_sem.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0001}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}
  rgbd_sem_lr3e4:
    config: configs/baselines/rgbd_sem.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 250000, learning_rate: 0.0003}, torch_threads: 1, visuomotor: {cnn_dtype: float32}}
    export: models/visuomotor_grid/{run}/seed{seed}

evals:
  - {<<: *val, name: esdf_lr1e5, policy: esdf_lr1e5, label: "ESDF lr 1e-5", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: esdf_lr1e4, policy: esdf_lr1e4, label: "ESDF lr 1e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: esdf_lr3e4, policy: esdf_lr3e4, label: "ESDF lr 3e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgb_lr1e5, policy: rgb_lr1e5, label: "RGB lr 1e-5", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgb_lr1e4, policy: rgb_lr1e4, label: "RGB lr 1e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgb_lr3e4, policy: rgb_lr3e4, label: "RGB lr 3e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgbd_sem_lr1e5, policy: rgbd_sem_lr1e5, label: "RGB-D + Sem. lr 1e-5", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgbd_sem_lr1e4, policy: rgbd_sem_lr1e4, label: "RGB-D + Sem. lr 1e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: rgbd_sem_lr3e4, policy: rgbd_sem_lr3e4, label: "RGB-D + Sem. lr 3e-4", export: 'models/visuomotor_grid/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: gcn, policy: models/dsgnav_gcn/policy.pt, label: "GCN (models/dsgnav_gcn, 2 x 10^6 steps)", export: models/visuomotor_grid/references/gcn_validation.json}
  - {<<: *val, name: random, policy: random, label: random, export: models/visuomotor_grid/references/random_validation.json}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true

figures:
  - {kind: curves, spread: false, runs: [esdf_lr1e5, esdf_lr1e4, esdf_lr3e4, rgb_lr1e5, rgb_lr1e4, rgb_lr3e4, rgbd_sem_lr1e5, rgbd_sem_lr1e4, rgbd_sem_lr3e4], out: visuomotor_grid_curves.png}

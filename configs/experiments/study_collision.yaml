# dsgnav experiment study_collision: the learner study's collision-penalty variant (issue 12),
# on its own page. It is run `collision_penalty` of configs/experiments/study.yaml (the same
# resolved config, so the same cached job), 2 training seeds x 10^6 steps, evaluated on the
# study's validation offices gen-3000..gen-3009 (10 episodes each, episode seed 0) exactly
# as the study's rows are; its trainings and reports are exported to models/study/, so a
# fresh clone renders this page with `--adopt models/` and trains nothing.
title: Collision penalty, a variant of the learner study (validation offices gen-3000..3009)
description: |
  The learner study's "+ 1,000 generated training offices" setting (docs/results/study.md:
  configs/gcn_default.yaml on office generator v2, the semantic class one-hot, unit feature
  scaling, office-1..4 + gen-10000..gen-10999 with 4 episodes per drawn office) with a
  collision penalty of -0.05 per colliding step added to the paper's reward. A variant
  only: the paper's reward (no collision term) stays the default, and the proposed model
  does not use it. Every row: the 100 validation episodes of the study, stochastic actions;
  the learned row is the mean over its 2 training seeds [min, max of the per-seed means].
  The setting it varies is the study's `gen_offices` row (docs/results/study.md, the same
  evaluation settings): 20.6 [19.1, 22.1]% targets found, 121.8 [119.6, 124.0] collisions,
  66.0 [62.0, 70.1] m^2 explored. The explorer row is the study's too (9.7% there): the
  same episodes give the same number.

anchors:
  pool: &pool
    sim: {generator: 2}
    scenes: [office-1, office-2, office-3, office-4, gen-10000..gen-10999]
    scene_repeat: 4
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2

runs:
  collision_penalty:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: {<<: *pool, collision_reward: -0.05}, model: {class_encoding: onehot, feature_scaling: unit}}
    export: models/study/{run}/seed{seed}

evals:
  - {<<: *val, name: collision_penalty, policy: collision_penalty, label: "gen_offices + collision penalty -0.05 (variant)", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: explorer, policy: explorer, label: explorer (baseline)}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  note: |
    Reading (2 seeds x 10^6 steps, against the study's gen_offices row): the penalty cuts
    collisions five-fold (24.6 [18.9, 30.4] against 121.8 [119.6, 124.0]; blocked
    collisions 17.3 per episode) and costs targets: 17.8 [17.1, 18.5]% against 20.6
    [19.1, 22.1]%, the seeds' ranges apart, with less floor explored (59.4 against 66.0
    m^2) and a shorter path (64.2 m). The policy learns to avoid walls by moving less, not
    to search better; the paper's reward stays the default.

figures:
  - {kind: curves, spread: true, runs: [collision_penalty], out: study_collision_curves.png}

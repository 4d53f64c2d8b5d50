# dsgnav experiment study: the learner study of issue 12 on the calibrated task (office
# generator v2). Each setting adds one change to the one above it, 2 training seeds x 10^6
# steps each; settings are compared on the validation offices gen-3000..gen-3009 only
# (10 episodes each, episode seed 0), never on office-5..7. Every training and its report
# are exported to models/study/{run}/seed{seed}, so a later session adopts them
# (`--adopt models/`).
title: Learner study on the calibrated task (validation offices gen-3000..3009)
description: |
  The committed GCN's config (configs/gcn_default.yaml: the paper's network, PPO preset
  `default`, the paper's reward) on office generator version 2, then one change at a time:
  the semantic class one-hot in the model's input layer; unit feature scaling (positions /
  5 m, the node category one-hot); training on office-1..4 plus the generated offices
  gen-10000..gen-10999 (each environment keeps a drawn office for 4 episodes); the entropy
  weight annealed 0.03 -> 0.003; and, as a variant only (the paper's reward stays the
  default), a collision penalty of -0.05 per colliding step. Every row: the mean over its
  2 training seeds [min, max of the per-seed means] on the 100 validation episodes.

anchors:
  v2: &v2 {env: {sim: {generator: 2}}}
  onehot: &onehot {class_encoding: onehot}
  unit: &unit {class_encoding: onehot, feature_scaling: unit}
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
  paper_features:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: *v2
    export: models/study/{run}/seed{seed}
  onehot_class:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: {sim: {generator: 2}}, model: *onehot}
    export: models/study/{run}/seed{seed}
  unit_scaling:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: {sim: {generator: 2}}, model: *unit}
    export: models/study/{run}/seed{seed}
  gen_offices:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: *pool, model: *unit}
    export: models/study/{run}/seed{seed}
  entropy_anneal:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: *pool, model: *unit, ppo: {ent_coef_final: 0.003}}
    export: models/study/{run}/seed{seed}
  # a variant only (the paper's reward, no collision term, stays the default): a penalty
  # of -0.05 per colliding step on top of gen_offices
  collision_penalty:
    config: configs/gcn_default.yaml
    seeds: [0, 1]
    overrides: {env: {<<: *pool, collision_reward: -0.05}, model: *unit}
    export: models/study/{run}/seed{seed}
evals:
  - {<<: *val, name: paper_features, policy: paper_features, label: "paper's features (raw class id)", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: onehot_class, policy: onehot_class, label: "+ one-hot class", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: unit_scaling, policy: unit_scaling, label: "+ unit feature scaling", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: gen_offices, policy: gen_offices, label: "+ 1,000 generated training offices", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: entropy_anneal, policy: entropy_anneal, label: "+ entropy 0.03 -> 0.003", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: collision_penalty, policy: collision_penalty, label: "gen_offices + collision penalty -0.05 (variant)", export: 'models/study/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: explorer, policy: explorer, label: explorer (baseline)}
  - {<<: *val, name: sweeper, policy: sweeper, label: sweeper}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  note: |
    Reading (2 seeds x 10^6 steps each, so only large differences count): the one-hot
    class is the one clear gain, 14.2 -> 21.2% with the seeds' ranges apart and the steps
    in target rooms 23 -> 42%: the raw class id was a feature the GCN could not use.
    Unit scaling (19.4) and the generated offices (20.6, with 20% fewer collisions) are
    within the seeds' spread of it; annealing the entropy to 0.003 hurts (16.5, collisions
    147 -> 206: a sharper policy pushes into walls). Every setting stays far below the
    paper's 44.2% and the privileged sweeper's 53.6% here; every learning curve still
    rises at 10^6 steps.

figures:
  - {kind: curves, spread: true, runs: [paper_features, onehot_class, unit_scaling, gen_offices, entropy_anneal, collision_penalty], out: study_curves.png}

# dsgnav experiment learner2_combos: the second stage of issue 27's screening (learner
# round 2). The options that helped alone in docs/results/learner2.md, combined, each at
# 3 training seeds x 2 x 10^6 steps (the budget of the round-1 model), on top of the
# round-1 config (configs/dsgnav_gcn_r1.yaml, = the committed models/dsgnav_gcn_r1). The
# round-1 model's own 3 seeds (2 x 10^6 steps, exported before) are the control. Chosen on
# the validation offices gen-3000..gen-3009 only (10 episodes each, episode seed 0);
# office-5..7 are evaluated for the winner only (docs/results/learner2_final.md, models/dsgnav_gcn).
title: Learner round 2, combinations (validation offices gen-3000..3009)
description: |
  The screening's best single options (docs/results/learner2.md, 5 x 10^5 steps) combined
  and trained at the round-1 budget, 2 x 10^6 steps, training seeds 0, 1, 2: **combo**
  is 5 GCN layers (and 5 pruning hops), the unseen neighbours of seen places revealed,
  a room's entered flag and visited fraction (12 node features), and a DAgger warm start
  from the frontier planner (4 rounds x 8 episodes); **combo_3_layers** is combo with the
  paper's 3 GCN layers (and 3 pruning hops), ~25% less compute per step. 4x the minibatch
  steps per batch (the third option that helped alone) is not combined: at ~1.4x the
  cost per step its 3 seeds did not fit the session's compute. The control is the
  round-1 model (configs/dsgnav_gcn_r1.yaml, its three committed seeds). Every row: the
  mean over its training seeds [min, max of the per-seed means] on the 100 validation
  episodes; the frontier planner (classical, non-privileged) and the sweeper
  (privileged) beside them.

anchors:
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2
  combo: &combo
    model: {gcn_layers: 5, in_features: 12}
    env: {observation: {hops: 5, reveal_neighbours: true, room_memory: true}}
    dagger: {rounds: 4, episodes_per_round: 8}

runs:
  round1:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/dsgnav_gcn_r1/seeds/seed{seed}
  combo:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    overrides: *combo
    export: models/learner2/{run}/seed{seed}
  combo_3_layers:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    overrides:
      model: {in_features: 12}
      env: {observation: {reveal_neighbours: true, room_memory: true}}
      dagger: {rounds: 4, episodes_per_round: 8}
    export: models/learner2/{run}/seed{seed}

evals:
  - {<<: *val, name: round1, policy: round1, label: "round 1 (configs/dsgnav_gcn_r1.yaml)", export: 'models/dsgnav_gcn_r1/seeds/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: combo, policy: combo, label: "combo: 5 layers + neighbours revealed + room memory + DAgger", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: combo_3_layers, policy: combo_3_layers, label: "combo_3_layers: combo with 3 GCN layers", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: explorer, policy: explorer, label: explorer (scripted baseline), export: models/learner2/references/explorer_validation.json}
  - {<<: *val, name: frontier, policy: frontier, label: frontier, export: models/learner2/references/frontier_validation.json}
  - {<<: *val, name: sweeper, policy: sweeper, label: sweeper (privileged), export: models/learner2/references/sweeper_validation.json}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paths: true

figures:
  - {kind: curves, spread: true, runs: [round1, combo, combo_3_layers], out: learner2_combos_curves.png}

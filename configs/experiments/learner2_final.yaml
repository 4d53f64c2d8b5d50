# dsgnav experiment learner2_final: issue 27's new proposed model (configs/dsgnav_gcn.yaml,
# the winner of docs/results/learner2_combos.md, chosen on the validation offices) evaluated
# once on the test offices office-5..7, beside round 1 (configs/dsgnav_gcn_r1.yaml) and the
# reference planners. Trainings and reports are the committed ones (`--adopt models/`):
# models/dsgnav_gcn/seeds/seedN, models/dsgnav_gcn_r1/seeds/seedN, models/baselines.
title: The new proposed model (learner round 2) on the test offices office-5..7
description: |
  The proposed model of the learner's round 2 (configs/dsgnav_gcn.yaml: the winning
  combination of docs/results/learner2_combos.md, 3 training seeds x 2 x 10^6 steps)
  against round 1 (configs/dsgnav_gcn_r1.yaml, models/dsgnav_gcn_r1: the same budget and
  seeds), the frontier planner (classical, non-privileged: it knows only what the robot
  observed), the explorer and random, and the privileged sweeper and oracle (they read
  the simulator's floor plan and targets). Every row: office-5..7 x 50 episodes, episode
  seed 0, stochastic actions; a learned row is the mean over its 3 training seeds [min,
  max of the per-seed means]. The validation rows (gen-3000..3009 x 10) chose the
  committed seed of each model; the test offices were evaluated once, after the choice.

anchors:
  office: &office {scenes: [office-5, office-6, office-7], episodes: 50, seed: 0, generator: 2}
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2

runs:
  proposed:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/dsgnav_gcn/seeds/seed{seed}
  round1:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/dsgnav_gcn_r1/seeds/seed{seed}

evals:
  - {<<: *office, name: proposed, policy: proposed, label: "Proposed, round 2 (configs/dsgnav_gcn.yaml)", export: 'models/dsgnav_gcn/seeds/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: round1, policy: round1, label: "Proposed, round 1 (configs/dsgnav_gcn_r1.yaml)", export: 'models/dsgnav_gcn_r1/seeds/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: frontier, policy: frontier, label: frontier, export: models/baselines/frontier/eval_office5-7.json}
  - {<<: *office, name: explorer, policy: explorer, label: explorer (scripted), export: models/baselines/references/explorer_office5-7.json}
  - {<<: *office, name: random, policy: random, label: random, export: models/baselines/references/random_office5-7.json}
  - {<<: *office, name: sweeper, policy: sweeper, label: sweeper (privileged), export: models/baselines/references/sweeper_office5-7.json}
  - {<<: *office, name: oracle, policy: oracle, label: oracle (privileged), export: models/baselines/references/oracle_office5-7.json}
  - {<<: *val, name: proposed_val, policy: proposed, label: "Proposed, round 2 (selects the committed seed)", export: 'models/dsgnav_gcn/seeds/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: round1_val, policy: round1, label: "Proposed, round 1 (selected its committed seed)", export: 'models/dsgnav_gcn_r1/seeds/seed{train_seed}/eval_validation.json'}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paths: true
  paper:
    # Ravichandran et al. (ICRA 2022), Table 1, on their offices
    proposed: {targets_found_pct: [44.2, 42.7, 45.7], collisions: [90.0, 84.3, 95.6], area_explored: [59.1, 57.7, 60.5]}

figures:
  - {kind: curves, spread: true, runs: [proposed, round1], out: learner2_final_curves.png}

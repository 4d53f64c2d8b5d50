# dsgnav experiment ablations_r1: the paper's Tables 2-3 (ablations) on the calibrated task
# for the round-1 model: the proposed model and its four trained ablations, each 3 training
# seeds x 2 x 10^6 steps from configs/dsgnav_gcn_r1.yaml, evaluated on the test offices
# (docs/results/ablations_r1.md). The ablations of today's model: dsgnav experiment ablations.
title: Ablations of the round-1 model (office-5..7, generator v2)
description: |
  The proposed model (configs/dsgnav_gcn_r1.yaml) and the paper's ablations, each trained
  with the same budget and seeds: No Hierarchy (object and room nodes removed: places
  only), No Memory (no traversal flag), No Occlusion Check (places revealed through
  walls), No Action Layer (no action nodes: the readout mean-pools over all nodes). Every
  row: office-5..7 x 50 episodes, episode seed 0, stochastic actions, the mean over 3
  training seeds [min, max of the per-seed means]. The delayed-rooms study is an
  evaluation of the proposed model (dsgnav experiment noise).
  Action draws: Proposed seeds 0 and 1 and the first 819,200 steps of Proposed seed 2
  and of No Hierarchy seed 0 sampled their actions from torch's global generator; the
  rest of those two runs and every other run from one generator per environment
  (dsgnav_lab.ppo.ActionSampler, issue 14). Both are valid draws of the same training
  procedure; a seed's run differs between the two, nothing else does.

anchors:
  office: &office {scenes: [office-5, office-6, office-7], episodes: 50, seed: 0, generator: 2}
  # the validation offices of the learner study: which training seed is committed
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2

runs:
  proposed:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/dsgnav_gcn_r1/seeds/seed{seed}
  no_hierarchy:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/ablations/{run}/seed{seed}
    overrides: {env: {observation: {no_hierarchy: true}}}
  no_memory:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/ablations/{run}/seed{seed}
    overrides: {env: {observation: {no_memory: true}}}
  no_occlusion_check:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/ablations/{run}/seed{seed}
    overrides: {env: {observation: {no_occlusion_check: true}}}
  no_action_layer:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1, 2]
    export: models/ablations/{run}/seed{seed}
    overrides: {env: {observation: {no_action_layer: true}}, model: {readout: mean_pool}}

evals:
  - {<<: *office, name: proposed, policy: proposed, label: Proposed, export: 'models/dsgnav_gcn_r1/seeds/seed{train_seed}/eval_office5-7.json'}
  - {<<: *val, name: proposed_val, policy: proposed, label: "Proposed, validation offices (selects the committed seed)", export: 'models/dsgnav_gcn_r1/seeds/seed{train_seed}/eval_validation.json'}
  - {<<: *office, name: no_hierarchy, policy: no_hierarchy, label: No Hierarchy, export: 'models/ablations/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_memory, policy: no_memory, label: No Memory, export: 'models/ablations/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_occlusion_check, policy: no_occlusion_check, label: No Occ. Check, export: 'models/ablations/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_action_layer, policy: no_action_layer, label: No Action Layer, export: 'models/ablations/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: explorer, policy: explorer, label: explorer (baseline)}
  - {<<: *office, name: frontier, policy: frontier, label: frontier, export: models/baselines/frontier/eval_office5-7.json}
  - {<<: *office, name: sweeper, policy: sweeper, label: sweeper (privileged)}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paper:
    # Ravichandran et al. (ICRA 2022), Tables 2-3, on their offices
    proposed: {targets_found_pct: [44.2, 42.7, 45.7], collisions: [90.0, 84.3, 95.6], area_explored: [59.1, 57.7, 60.5]}
    no_hierarchy: {targets_found_pct: [41.9, 40.5, 43.3], collisions: [91.9, 85.6, 98.3], area_explored: [58.3, 56.8, 59.7]}
    no_memory: {targets_found_pct: [38.6, 37.3, 39.9], collisions: [67.2, 61.6, 72.4], area_explored: [53.0, 51.6, 54.4]}
    no_occlusion_check: {targets_found_pct: [31.7, 30.3, 33.0], collisions: [229.8, 222.6, 236.9], area_explored: [35.7, 34.3, 37.1]}
    no_action_layer: {targets_found_pct: [8.7, 8.2, 9.2], collisions: [377.9, 374.2, 382.0], area_explored: [8.5, 7.8, 9.2]}
  # the paper's orderings (Tables 2-3): each ablation finds fewer targets than the
  # proposed model, the ablations in the order of their targets found, and the two
  # collision orderings the paper discusses (no memory collides less, no occlusion check
  # more)
  orderings:
    - {higher: proposed, lower: no_hierarchy}
    - {higher: proposed, lower: no_memory}
    - {higher: proposed, lower: no_occlusion_check}
    - {higher: proposed, lower: no_action_layer}
    - {higher: no_hierarchy, lower: no_memory}
    - {higher: no_memory, lower: no_occlusion_check}
    - {higher: no_occlusion_check, lower: no_action_layer}
    - {higher: proposed, lower: no_memory, measure: collisions}
    - {higher: no_occlusion_check, lower: proposed, measure: collisions}
  note: |
    "paper": the paper's agents on its own offices (not these), for the orderings.
    Reading: here the hierarchy and the action layer matter most (removing either costs
    about 12.7 points of the proposed model's 23.6), memory less (4.4 points, and without
    it the policy collides less than half as often and covers more floor), and the
    occlusion check is within noise. No Action Layer finds 10.9% (the paper's 8.7%) but,
    unlike the paper's (377.9 collisions, 8.5 m^2), it still moves: 151.6 collisions and
    35.9 m^2, below the scripted explorer's 39.3 m^2. Every learned row stays far below
    the paper's numbers on these offices.

figures:
  - {kind: curves, spread: true, runs: [proposed, no_hierarchy, no_memory, no_occlusion_check, no_action_layer], out: ablations_r1_curves.png}
  - {kind: trajectory, rows: [proposed, no_hierarchy, no_memory], episode: 0, out: ablations_r1_paths.png}

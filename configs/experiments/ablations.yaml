# dsgnav experiment ablations: the paper's Tables 2-3 (ablations) for the proposed model of
# learner round 2 (configs/dsgnav_gcn.yaml, models/dsgnav_gcn; issue 30, item 2): the
# paper's four ablations and the three options round 2 added, each removed from the
# proposed config, 3 training seeds x 2 x 10^6 steps (the proposed model's budget),
# evaluated on the test offices (docs/results/ablations.md). The proposed rows are the
# committed seeds of models/dsgnav_gcn/seeds (adopted). Round 1's ablations:
# dsgnav experiment ablations_r1.
title: Ablations (office-5..7, generator v2)
description: |
  The proposed model (configs/dsgnav_gcn.yaml: the paper's GCN with the unseen neighbours
  of seen places revealed, a room's entered flag and visited fraction as two more node
  features, and a DAgger warm start from the frontier planner) and its ablations, each
  trained with the same budget (2 x 10^6 steps) and seeds (0, 1, 2): the paper's No
  Hierarchy (object and room nodes removed: places only), No Memory (no traversal flag;
  the room memory, memory too, keeps only the room the robot stands in, visited 0), No Occlusion Check (places revealed
  through walls), No Action Layer (no action nodes: the readout mean-pools over all
  nodes); and the three options of learner round 2, one at a time: no room memory (the
  paper's 10 node features), no revealed neighbours, no DAgger warm start (PPO from
  scratch). Every row: office-5..7 x 50 episodes, episode seed 0, stochastic actions, the
  mean over 3 training seeds [min, max of the per-seed means].

anchors:
  office: &office {scenes: [office-5, office-6, office-7], episodes: 50, seed: 0, generator: 2}

runs:
  proposed:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/dsgnav_gcn/seeds/seed{seed}
  no_hierarchy:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {no_hierarchy: true}}}
  no_memory:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {no_memory: true}}}
  no_occlusion_check:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {no_occlusion_check: true}}}
  no_action_layer:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {no_action_layer: true}}, model: {readout: mean_pool}}
  no_room_memory:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {room_memory: false}}, model: {in_features: 10}}
  no_reveal_neighbours:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {env: {observation: {reveal_neighbours: false}}}
  no_dagger:
    config: configs/dsgnav_gcn.yaml
    seeds: [0, 1, 2]
    export: models/ablations2/{run}/seed{seed}
    overrides: {dagger: {rounds: 0}}

evals:
  - {<<: *office, name: proposed, policy: proposed, label: Proposed, export: 'models/dsgnav_gcn/seeds/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_hierarchy, policy: no_hierarchy, label: No Hierarchy, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_memory, policy: no_memory, label: No Memory, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_occlusion_check, policy: no_occlusion_check, label: No Occ. Check, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_action_layer, policy: no_action_layer, label: No Action Layer, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_room_memory, policy: no_room_memory, label: no room memory, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_reveal_neighbours, policy: no_reveal_neighbours, label: no revealed neighbours, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: no_dagger, policy: no_dagger, label: no DAgger warm start, export: 'models/ablations2/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: frontier, policy: frontier, label: frontier, export: models/baselines/frontier/eval_office5-7.json}
  - {<<: *office, name: sweeper, policy: sweeper, label: sweeper (privileged), export: models/baselines/references/sweeper_office5-7.json}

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
  # the paper's orderings (Tables 2-3), then each round-2 option against its removal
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
    - {higher: proposed, lower: no_room_memory}
    - {higher: proposed, lower: no_reveal_neighbours}
    - {higher: proposed, lower: no_dagger}
  note: |
    "paper": the paper's agents on its own offices (not these), for the orderings.

figures:
  - {kind: curves, spread: true, runs: [proposed, no_hierarchy, no_memory, no_occlusion_check, no_action_layer, no_room_memory, no_reveal_neighbours, no_dagger], out: ablations_curves.png}
  - {kind: trajectory, rows: [proposed, no_hierarchy, no_memory], episode: 0, out: ablations_paths.png}

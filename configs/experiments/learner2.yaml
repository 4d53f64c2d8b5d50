# dsgnav experiment learner2: the screening study of issue 27 (learner round 2). Each row
# changes one thing of the proposed model's config (configs/dsgnav_gcn_r1.yaml) at 5 x 10^5
# steps, 2 training seeds; today's config at the same budget is the control. Settings are
# compared on the validation offices gen-3000..gen-3009 only (10 episodes each, episode
# seed 0), never on office-5..7. Every training and its report are exported to
# models/learner2/{run}/seed{seed}, so a later session adopts them (`--adopt models/`).
title: Learner round 2, screening (validation offices gen-3000..3009)
description: |
  One change at a time to the proposed model's config (configs/dsgnav_gcn_r1.yaml), each
  trained for 5 x 10^5 steps with training seeds 0 and 1 (the paper's 30 x 128
  optimisation: seed 0 only, it costs ~6x the others): the control (today's config at
  the same budget); gamma 0.995 and lambda 0.95 (an advantage horizon of ~70 steps
  instead of ~9); 4x today's minibatch steps per batch (minibatch 256, 4 epochs: 64
  steps); the paper's optimisation (minibatch 128, 30 epochs: 960 steps); 5 GCN layers
  (and 5 pruning hops); the observation options (each alone): the unseen neighbours of
  seen places revealed (the authors' code), a frontier feature per place, a room's
  entered flag and visited fraction, room-room links through doors; an asymmetric critic
  (6 privileged inputs at training time only: dsgnav_lab.privileged); and, as a variant
  only, a coverage reward of 0.02 per m^2 of newly covered target-room floor; a warm start
  by DAgger from the frontier planner (4 rounds x 8 episodes = 12,800 labelled steps, the
  expert driving with probability 1, 1/2, 1/4, 1/8), then PPO. Every row: the mean over its training seeds [min, max of the
  per-seed means] on the 100 validation episodes; the frontier planner (classical,
  non-privileged) and the sweeper (privileged) beside them.

anchors:
  val: &val
    group: validation
    scenes: [gen-3000, gen-3001, gen-3002, gen-3003, gen-3004, gen-3005, gen-3006, gen-3007, gen-3008, gen-3009]
    episodes: 10
    seed: 0
    generator: 2
  budget: &budget {total_steps: 500000}

runs:
  control:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget}
    export: models/learner2/{run}/seed{seed}
  gamma_lambda:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: {total_steps: 500000, gamma: 0.995, gae_lambda: 0.95}}
    export: models/learner2/{run}/seed{seed}
  intensity_4x:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: {total_steps: 500000, minibatch_size: 256}}
    export: models/learner2/{run}/seed{seed}
  gcn_5_layers:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, model: {gcn_layers: 5}, env: {observation: {hops: 5}}}
    export: models/learner2/{run}/seed{seed}
  dagger_frontier:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, dagger: {rounds: 4, episodes_per_round: 8}}
    export: models/learner2/{run}/seed{seed}
  reveal_neighbours:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, env: {observation: {reveal_neighbours: true}}}
    export: models/learner2/{run}/seed{seed}
  frontier_feature:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, env: {observation: {frontier_feature: true}}, model: {in_features: 11}}
    export: models/learner2/{run}/seed{seed}
  room_memory:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, env: {observation: {room_memory: true}}, model: {in_features: 12}}
    export: models/learner2/{run}/seed{seed}
  room_links:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, env: {observation: {room_links: true}}}
    export: models/learner2/{run}/seed{seed}
  asymmetric_critic:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: {total_steps: 500000, bootstrap_truncated: false}, model: {critic_privileged: 6}}
    export: models/learner2/{run}/seed{seed}
  coverage_reward:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0, 1]
    overrides: {ppo: *budget, env: {coverage_reward: 0.02}}
    export: models/learner2/{run}/seed{seed}
  paper_intensity:
    config: configs/dsgnav_gcn_r1.yaml
    seeds: [0]
    overrides: {ppo: {total_steps: 500000, minibatch_size: 128, update_epochs: 30}}
    export: models/learner2/{run}/seed{seed}

evals:
  - {<<: *val, name: control, policy: control, label: "control (configs/dsgnav_gcn_r1.yaml)", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: gamma_lambda, policy: gamma_lambda, label: "gamma 0.995, lambda 0.95", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: intensity_4x, policy: intensity_4x, label: "4x minibatch steps (256 x 4 epochs)", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: gcn_5_layers, policy: gcn_5_layers, label: "5 GCN layers", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: reveal_neighbours, policy: reveal_neighbours, label: "reveal the unseen neighbours of seen places", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: frontier_feature, policy: frontier_feature, label: "frontier feature per place", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: room_memory, policy: room_memory, label: "room entered flag + visited fraction", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: room_links, policy: room_links, label: "room-room links through doors", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: asymmetric_critic, policy: asymmetric_critic, label: "asymmetric critic (6 privileged inputs, training only)", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: coverage_reward, policy: coverage_reward, label: "coverage reward 0.02 per m^2 (variant)", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: dagger_frontier, policy: dagger_frontier, label: "DAgger from the frontier planner (4 rounds x 8 episodes), then PPO", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: paper_intensity, policy: paper_intensity, label: "the paper's optimisation (128 x 30 epochs, seed 0)", export: 'models/learner2/{name}/seed{train_seed}/eval_validation.json'}
  - {<<: *val, name: explorer, policy: explorer, label: explorer (scripted baseline), export: models/learner2/references/explorer_validation.json}
  - {<<: *val, name: frontier, policy: frontier, label: frontier, export: models/learner2/references/frontier_validation.json}
  - {<<: *val, name: sweeper, policy: sweeper, label: sweeper (privileged), export: models/learner2/references/sweeper_validation.json}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paths: true

figures:
  - {kind: curves, spread: true, runs: [control, gamma_lambda, intensity_4x, gcn_5_layers, reveal_neighbours, frontier_feature, room_memory, room_links, asymmetric_critic, coverage_reward, dagger_frontier, paper_intensity], out: learner2_curves.png}

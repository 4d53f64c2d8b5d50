# dsgnav experiment table1: the paper's Table 1 on the calibrated task: the scene-graph
# policy against the visuomotor baselines (RGB, RGB-D + Semantics, ESDF), each trained for
# 5 x 10^5 steps, on the test offices (docs/results/table1.md). Issue 13.
title: Table 1 (office-5..7, generator v2)
description: |
  The paper's Table 1: the proposed GCN policy and the three visuomotor baselines
  (policy_node.atarinet: AtariNet CNN, linear 512, pose, GRU 256), every method trained for
  5 x 10^5 environment steps on the proposed model's task (configs/dsgnav_gcn_r1.yaml:
  office-1..4 + gen-10000..gen-10999, generator v2). Proposed: 3 training seeds (the mean
  over them [min, max of the per-seed means]); each image baseline: one seed. The committed GCN
  (round 1, models/dsgnav_gcn_r1) is an extra row with its own budget. Every row: office-5..7 x 50
  episodes, episode seed 0, stochastic actions.
  Deviations from the paper: 4 SGD epochs per batch instead of 8 (compute); 5 x 10^5
  steps for every method (the paper trained 10^6); our offices, renderer and ESDF crop,
  not the paper's Unity scenes; the semantic image enters as one channel of class ids /
  25 (the paper does not say how it encoded it); 16-step GRU training sequences replayed
  from stored states; the image networks' CNN and linear layer computed in bfloat16 (CPU
  autocast, weights and GRU float32; `visuomotor.cnn_dtype`) with two torch threads, for
  the CPU budget. Every training and report is exported (models/table1, models/baselines),
  so the table can be finished over several sessions: `--adopt models/` takes what an
  earlier one committed.

anchors:
  office: &office {scenes: [office-5, office-6, office-7], episodes: 50, seed: 0, generator: 2}
  # validation offices: the float16 check of the committed image weights (issue 13 item 7)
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
    overrides: {ppo: {total_steps: 500000}}
    export: models/table1/{run}/seed{seed}
  rgbd_sem: {config: configs/baselines/rgbd_sem.yaml, seeds: [0], export: 'models/baselines/{run}'}
  rgb: {config: configs/baselines/rgb.yaml, seeds: [0], export: 'models/baselines/{run}'}
  esdf: {config: configs/baselines/esdf.yaml, seeds: [0], export: 'models/baselines/{run}'}

evals:
  - {<<: *office, name: proposed, policy: proposed, label: Proposed (GCN 5 x 10^5), export: 'models/table1/{name}/seed{train_seed}/eval_office5-7.json'}
  - {<<: *office, name: rgbd_sem, policy: rgbd_sem, label: RGB-D + Sem., export: 'models/baselines/{name}/eval_office5-7.json'}
  - {<<: *office, name: rgb, policy: rgb, label: RGB, export: 'models/baselines/{name}/eval_office5-7.json'}
  - {<<: *office, name: esdf, policy: esdf, label: ESDF, export: 'models/baselines/{name}/eval_office5-7.json'}
  - {<<: *office, name: gcn_committed, policy: models/dsgnav_gcn_r1/policy.pt, label: "GCN round 1 (models/dsgnav_gcn_r1: its own budget, 2 x 10^6 steps)"}
  - {<<: *office, name: explorer, policy: explorer, label: explorer (scripted)}
  - {<<: *office, name: frontier, policy: frontier, label: frontier, export: models/baselines/frontier/eval_office5-7.json}
  - {<<: *office, name: bump, policy: bump, label: bump (scripted)}
  - {<<: *office, name: random, policy: random, label: random}
  - {<<: *office, name: sweeper, policy: sweeper, label: sweeper (privileged)}
  - {<<: *office, name: oracle, policy: oracle, label: oracle (privileged)}
  # float16 policy.pt (committed) against the float32 checkpoint.pt of the same training,
  # the same episode seeds and action draws: within noise, or the float32 weights get committed
  - {<<: *val, name: rgbd_sem_val16, policy: rgbd_sem, label: "RGB-D + Sem., float16 policy.pt", export: models/baselines/rgbd_sem/eval_validation_float16.json}
  - {<<: *val, name: rgbd_sem_val32, policy: rgbd_sem, weights: checkpoint, label: "RGB-D + Sem., float32 checkpoint.pt", export: models/baselines/rgbd_sem/eval_validation_float32.json}
  - {<<: *val, name: rgb_val16, policy: rgb, label: "RGB, float16 policy.pt", export: models/baselines/rgb/eval_validation_float16.json}
  - {<<: *val, name: rgb_val32, policy: rgb, weights: checkpoint, label: "RGB, float32 checkpoint.pt", export: models/baselines/rgb/eval_validation_float32.json}
  - {<<: *val, name: esdf_val16, policy: esdf, label: "ESDF, float16 policy.pt", export: models/baselines/esdf/eval_validation_float16.json}
  - {<<: *val, name: esdf_val32, policy: esdf, weights: checkpoint, label: "ESDF, float32 checkpoint.pt", export: models/baselines/esdf/eval_validation_float32.json}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paper:
    # Ravichandran et al. (ICRA 2022), Table 1, on their offices
    proposed: {targets_found_pct: [44.2, 42.7, 45.7], collisions: [90.0, 84.3, 95.6], area_explored: [59.1, 57.7, 60.5]}
    rgbd_sem: {targets_found_pct: [39.7, 38.4, 40.8], collisions: [45.3, 41.7, 48.8], area_explored: [53.3, 52.4, 54.3]}
    rgb: {targets_found_pct: [38.4, 37.4, 39.4], collisions: [82.4, 78.2, 86.3], area_explored: [50.0, 48.9, 51.1]}
    esdf: {targets_found_pct: [31.6, 30.3, 32.9], collisions: [197.5, 190.7, 204.2], area_explored: [38.6, 37.3, 39.8]}
  orderings:
    - {higher: proposed, lower: rgbd_sem}
    - {higher: rgbd_sem, lower: rgb}
    - {higher: rgb, lower: esdf}
  note: |
    "paper": the paper's agents on its own offices (not these), for the ordering
    (proposed > RGB-D + Sem. > RGB > ESDF).

    **Does the paper's ordering hold here?** At its top, yes: the proposed scene-graph
    policy finds the most targets of the learned agents (about twice RGB-D + Sem.'s, with
    all 3 of its training seeds above every baseline), and RGB-D + Sem. finds more than
    RGB. At its bottom, no: RGB < ESDF, reversed. After 5 x 10^5 steps at the paper's
    learning rate (1e-5) our RGB policy finds no more targets than the random walk: it
    learned to avoid walls (fewer collisions than random, more floor) and turns in place
    two steps of three, but not to search; ESDF, trained at 1e-4, finds twice as many.
    One training seed per image baseline: the RGB > ESDF reversal is one seed each, the
    proposed > RGB-D + Sem. gap is larger than the proposed policy's seed-to-seed spread.
    Every number here is below the paper's: these offices are harder (the privileged
    oracle, which knows every target, finds under 80%), and every method got half the
    paper's steps.

figures:
  - {kind: curves, spread: true, runs: [proposed, rgbd_sem, rgb, esdf], out: table1_curves.png}

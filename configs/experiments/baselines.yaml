# dsgnav experiment baselines: the baselines, the privileged reference agents and the
# committed GCN policy on the test offices, generator version 2 (docs/results/baselines.md).
title: Baselines on the test offices (office-5..7, generator v2)
description: |
  Every agent on the same 150 episodes (office-5..7 x 50, episode seed 0) of office
  generator version 2, the paper's stochastic actions. The oracle and the sweeper read the
  simulator's ground truth (privileged reference agents, never a robot's result). The GCN
  row is the committed policy `models/dsgnav_gcn_r1/policy.pt` (2 x 10^6 steps on generator
  version 2 offices, models/dsgnav_gcn_r1/README.md); beside it the earlier
  `models/dsgnav_gcn_v1/policy.pt`, trained on generator version 1 offices
  (models/dsgnav_gcn_v1/README.md).

# Every row: office-5..7, 50 episodes each, episode seed 0, generator 2.
evals:
  - {name: gcn, label: "GCN policy (round 1: models/dsgnav_gcn_r1)", policy: models/dsgnav_gcn_r1/policy.pt, generator: 2}
  - {name: gcn_v1, label: "GCN v1 (models/dsgnav_gcn_v1: trained on generator v1 offices)", policy: models/dsgnav_gcn_v1/policy.pt, generator: 2}
  - {name: explorer, policy: explorer, generator: 2}
  - {name: frontier, policy: frontier, generator: 2, export: models/baselines/frontier/eval_office5-7.json}
  - {name: bump, policy: bump, generator: 2}
  - {name: random, policy: random, generator: 2}
  - {name: oracle, policy: oracle, generator: 2}
  - {name: sweeper, policy: sweeper, generator: 2}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  diagnostics: true
  paper:
    # Ravichandran et al. (ICRA 2022), proposed method on their Unity offices
    gcn: {targets_found_pct: [44.2, 42.7, 45.7], collisions: [90.0, 84.3, 95.6], area_explored: [59.1, 57.7, 60.5]}
  note: |
    "paper": the paper's proposed agent on its own offices (not these), for scale.

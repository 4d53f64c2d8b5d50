# dsgnav experiment calibration: the task calibration's evaluations (docs/task-calibration.md),
# run by scripts/calibrate (`dsgnav experiment calibration --adopt docs/calibration`): every
# agent on the test offices (office-5..7 x 50 episodes) and on gen-2000..2019 (x 10
# episodes), episode seed 0, generator versions 1 (before) and 2 (after). The tables are
# dsgnav_lab.calibration's (docs/results/calibration.md); each report is also exported to
# docs/calibration/v<generator>/<group>_<label>.json.
title: Task calibration, generator v1 vs v2
description: |
  The reference agents (the privileged oracle and sweeper first), the baselines and the
  committed GCN policy under office generator versions 1 (before the calibration) and 2
  (after), on the test offices and on twenty generated offices; the bands are those of
  docs/task-calibration.md.

anchors:  # YAML anchors, merged into the rows below (`<<: *office`)
  office: &office {group: office, scenes: [office-5, office-6, office-7], episodes: 50, seed: 0}
  gen: &gen
    group: gen
    episodes: 10
    seed: 0
    scenes: [gen-2000, gen-2001, gen-2002, gen-2003, gen-2004, gen-2005, gen-2006, gen-2007, gen-2008, gen-2009, gen-2010, gen-2011, gen-2012, gen-2013, gen-2014, gen-2015, gen-2016, gen-2017, gen-2018, gen-2019]

evals:
  - {<<: *office, name: office_oracle_v1, label: oracle, policy: oracle, generator: 1}
  - {<<: *gen, name: gen_oracle_v1, label: oracle, policy: oracle, generator: 1}
  - {<<: *office, name: office_sweeper_v1, label: sweeper, policy: sweeper, generator: 1}
  - {<<: *gen, name: gen_sweeper_v1, label: sweeper, policy: sweeper, generator: 1}
  - {<<: *office, name: office_random_v1, label: random, policy: random, generator: 1}
  - {<<: *gen, name: gen_random_v1, label: random, policy: random, generator: 1}
  - {<<: *office, name: office_bump_v1, label: bump, policy: bump, generator: 1}
  - {<<: *gen, name: gen_bump_v1, label: bump, policy: bump, generator: 1}
  - {<<: *office, name: office_explorer_v1, label: explorer, policy: explorer, generator: 1}
  - {<<: *gen, name: gen_explorer_v1, label: explorer, policy: explorer, generator: 1}
  - {<<: *office, name: office_gcn_v1, label: gcn, policy: models/dsgnav_gcn_v1/policy.pt, generator: 1}
  - {<<: *gen, name: gen_gcn_v1, label: gcn, policy: models/dsgnav_gcn_v1/policy.pt, generator: 1}
  - {<<: *office, name: office_oracle_v2, label: oracle, policy: oracle, generator: 2}
  - {<<: *gen, name: gen_oracle_v2, label: oracle, policy: oracle, generator: 2}
  - {<<: *office, name: office_sweeper_v2, label: sweeper, policy: sweeper, generator: 2}
  - {<<: *gen, name: gen_sweeper_v2, label: sweeper, policy: sweeper, generator: 2}
  - {<<: *office, name: office_random_v2, label: random, policy: random, generator: 2}
  - {<<: *gen, name: gen_random_v2, label: random, policy: random, generator: 2}
  - {<<: *office, name: office_bump_v2, label: bump, policy: bump, generator: 2}
  - {<<: *gen, name: gen_bump_v2, label: bump, policy: bump, generator: 2}
  - {<<: *office, name: office_explorer_v2, label: explorer, policy: explorer, generator: 2}
  - {<<: *gen, name: gen_explorer_v2, label: explorer, policy: explorer, generator: 2}
  - {<<: *office, name: office_gcn_v2, label: gcn, policy: models/dsgnav_gcn_v1/policy.pt, generator: 2}
  - {<<: *gen, name: gen_gcn_v2, label: gcn, policy: models/dsgnav_gcn_v1/policy.pt, generator: 2}

table:
  kind: calibration
  floor: true

# Each finished evaluation is also the committed report scripts/calibrate always wrote
# (dsgnav_lab.calibration and docs/calibration/tables.md read these).
export: docs/calibration/v{generator}/{group}_{label}.json

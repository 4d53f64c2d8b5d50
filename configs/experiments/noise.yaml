# dsgnav experiment noise: the paper's noise studies (appendix) on the committed proposed
# model (round 2 since issue 30: models/dsgnav_gcn; the round-1 page is in git history at
# fb79772): trained without noise, noise drawn once per episode, at evaluation only. Every
# report exported to models/dsgnav_gcn/noise/, so a fresh clone runs nothing.
title: Noise studies (office-5..7, generator v2)
description: |
  The committed GCN policy (`models/dsgnav_gcn/policy.pt`, learner round 2: room memory,
  revealed neighbours, DAgger warm start; trained without observation noise) on the test offices under the paper's observation noise, drawn once per episode
  from the episode seed (dsg_node.observation): node position noise of SD 0.5 .. 2 m,
  semantic label corruption of 20 .. 80% of the object and room labels, and delayed rooms
  (a room node appears once half of its places were seen). Every row: office-5..7 x 50
  episodes, episode seed 0, stochastic actions; the same episodes as the clean row.

anchors:
  office: &office {scenes: [office-5, office-6, office-7], episodes: 50, seed: 0, generator: 2, policy: models/dsgnav_gcn/policy.pt}

evals:
  - {<<: *office, name: clean, label: no noise, export: models/dsgnav_gcn/noise/clean.json}
  - {<<: *office, name: position_0_5, label: position SD 0.5 m, group: position noise, observation: {position_noise_sd: 0.5}, export: models/dsgnav_gcn/noise/position_0_5.json}
  - {<<: *office, name: position_1_0, label: position SD 1 m, group: position noise, observation: {position_noise_sd: 1.0}, export: models/dsgnav_gcn/noise/position_1_0.json}
  - {<<: *office, name: position_1_5, label: position SD 1.5 m, group: position noise, observation: {position_noise_sd: 1.5}, export: models/dsgnav_gcn/noise/position_1_5.json}
  - {<<: *office, name: position_2_0, label: position SD 2 m, group: position noise, observation: {position_noise_sd: 2.0}, export: models/dsgnav_gcn/noise/position_2_0.json}
  - {<<: *office, name: labels_20, label: 20% labels corrupted, group: label corruption, observation: {label_corruption: 0.2}, export: models/dsgnav_gcn/noise/labels_20.json}
  - {<<: *office, name: labels_40, label: 40% labels corrupted, group: label corruption, observation: {label_corruption: 0.4}, export: models/dsgnav_gcn/noise/labels_40.json}
  - {<<: *office, name: labels_60, label: 60% labels corrupted, group: label corruption, observation: {label_corruption: 0.6}, export: models/dsgnav_gcn/noise/labels_60.json}
  - {<<: *office, name: labels_80, label: 80% labels corrupted, group: label corruption, observation: {label_corruption: 0.8}, export: models/dsgnav_gcn/noise/labels_80.json}
  - {<<: *office, name: delayed_rooms, label: delayed rooms (50% of places), group: delayed rooms, observation: {delayed_rooms: 0.5}, export: models/dsgnav_gcn/noise/delayed_rooms.json}

table:
  kind: metrics
  columns: [targets_found_pct, collisions, area_explored, path_length]
  paper:
    # Ravichandran et al. (ICRA 2022), on their offices: appendix curves and Table 3
    clean: {targets_found_pct: [44.2, 42.7, 45.7], collisions: [90.0, 84.3, 95.6], area_explored: [59.1, 57.7, 60.5]}
    position_0_5: {targets_found_pct: 40.0}
    position_1_0: {targets_found_pct: 31.7}
    position_1_5: {targets_found_pct: 22.3}
    position_2_0: {targets_found_pct: 15.6}
    labels_20: {targets_found_pct: 43.0}
    labels_40: {targets_found_pct: 42.0}
    labels_60: {targets_found_pct: 40.2}
    labels_80: {targets_found_pct: 39.3}
    delayed_rooms: {targets_found_pct: [43.0, 40.2, 45.9], collisions: [98.0, 85.5, 109.7], area_explored: [57.7, 55.0, 60.6]}
  note: |
    "paper": the paper's proposed agent on its own offices, for the shape of each curve
    (its label-corruption curve starts at 44.7, a separate evaluation in the paper).

    Reading: every kind of noise costs this policy far more than the paper's. 20% of the
    labels corrupted costs 7.8 of its 27.5 points (the paper's: 1.2 of 44.2), position
    noise of SD 0.5 m 8.5 points (paper 4.2), delayed rooms 14.9 points (paper 1.2): the
    policy leans on the object and room labels and on the room nodes being there, where
    the paper's agent kept searching without them. Round 1 (models/dsgnav_gcn_r1; this
    page at fb79772) degraded the same way: 23.9 clean, 17.0 at 20% labels, 16.5 at SD
    0.5 m, 13.0 with delayed rooms.

figures:
  - kind: noise
    rows: [clean, position_0_5, position_1_0, position_1_5, position_2_0]
    x: position_noise_sd
    columns: [targets_found_pct, collisions, area_explored]
    paper: {targets_found_pct: [44.2, 40.0, 31.7, 22.3, 15.6]}
    out: noise_position.png
  - kind: noise
    rows: [clean, labels_20, labels_40, labels_60, labels_80]
    x: label_corruption
    columns: [targets_found_pct, collisions, area_explored]
    paper: {targets_found_pct: [44.7, 43.0, 42.0, 40.2, 39.3]}
    out: noise_labels.png

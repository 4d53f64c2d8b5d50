# dsgnav train configs/dsgnav_gcn.yaml --out runs/dsgnav_gcn
# The proposed model, round 2 (issue 27; round 1 is configs/dsgnav_gcn_r1.yaml and
# models/dsgnav_gcn_r1): round 1's task, reward and PPO (the calibrated offices, generator
# v2; the class one-hot and unit feature scaling in the input layer; office-1..4 plus
# gen-10000..gen-10999, 4 episodes per drawn office; PPO preset `default`, 2 x 10^6 steps)
# with the winning combination of the learner's round 2, chosen on the validation offices
# gen-3000..3009 (docs/results/learner2.md, docs/results/learner2_combos.md): the unseen
# neighbours of seen places revealed (the authors' code), a room's entered flag and
# visited fraction as 2 more node features (12 in all), and a DAgger warm start from the
# frontier planner (4 rounds x 8 episodes) before PPO; the paper's 3 GCN layers. The
# committed model (models/dsgnav_gcn/) is trained from it by `dsgnav experiment
# learner2_combos` (run `combo_3_layers`, seeds 0, 1, 2: ppo.seed) and evaluated on the
# test offices by `dsgnav experiment learner2_final` (run `proposed`, the same trainings).
# Fields not named here are TrainConfig's defaults (src/dsgnav_lab/train_config.py).
ppo:
  total_steps: 2000000
  num_envs: 8
  batch_size: 4096
  minibatch_size: 1024
  update_epochs: 4
  learning_rate: 0.0005
  gamma: 0.99
  gae_lambda: 0.9
  clip_coef: 0.3
  vf_clip: 25.0
  vf_coef: 0.25
  ent_coef: 0.03
  seed: 0
model:
  class_encoding: onehot
  feature_scaling: unit
  in_features: 12
env:
  scenes: [office-1, office-2, office-3, office-4, gen-10000..gen-10999]
  scene_repeat: 4
  sim:
    sensors: []
    generator: 2
  observation:
    reveal_neighbours: true
    room_memory: true
dagger:
  rounds: 4
  episodes_per_round: 8
checkpoint_every_steps: 100000
torch_threads: 1

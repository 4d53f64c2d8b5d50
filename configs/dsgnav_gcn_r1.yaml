# dsgnav train configs/dsgnav_gcn_r1.yaml --out runs/dsgnav_gcn_r1
# Round 1 of the proposed model (models/dsgnav_gcn_r1), kept unchanged; the learner round 2
# (docs/results/learner2_combos.md) builds on it.
# The proposed model on the calibrated task (office generator v2): the paper's network and
# reward, PPO preset `default`, with the learner study's choices (docs/results/study.md,
# chosen on the validation offices gen-3000..3009): the semantic class one-hot and unit
# feature scaling in the model's input layer, training on office-1..4 plus the generated
# offices gen-10000..gen-10999 (4 episodes per drawn office). 2 x 10^6 steps. The
# committed model (models/dsgnav_gcn/) and the ablations are trained from it by
# `dsgnav experiment ablations` (seeds 0, 1, 2: ppo.seed).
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
env:
  scenes: [office-1, office-2, office-3, office-4, gen-10000..gen-10999]
  scene_repeat: 4
  sim:
    sensors: []
    generator: 2
checkpoint_every_steps: 100000
torch_threads: 1

# dsgnav train configs/baselines/rgbd_sem.yaml --out runs/baseline_rgbd_sem
# The paper's visuomotor baseline on input `rgbd_sem` (Table 1; policy_node.atarinet: AtariNet
# CNN, linear 512, pose, GRU 256, linear actor and critic), trained by the same PPO module
# as the GCN with its recurrent path (16-step sequences replayed from stored GRU states).
# The paper's baseline PPO settings (paper-facts: lr 0.00001, batch 512, minibatch 128)
# except 4 SGD epochs instead of 8 (compute, issue 13); the rest is the `paper` preset
# (gamma 0.99, GAE lambda 0.9, clip 0.3, value coef 0.25, value clip 25, entropy 0.01).
# The task is the proposed model's (configs/dsgnav_gcn.yaml): office generator v2,
# office-1..4 + gen-10000..gen-10999, 4 episodes per drawn office. 5 x 10^5 steps.
ppo:
  total_steps: 500000
  num_envs: 8
  batch_size: 512
  minibatch_size: 128
  update_epochs: 4
  learning_rate: 0.00001
  gamma: 0.99
  gae_lambda: 0.9
  clip_coef: 0.3
  vf_clip: 25.0
  vf_coef: 0.25
  ent_coef: 0.01
  seq_len: 16
  seed: 0
env:
  scenes: [office-1, office-2, office-3, office-4, gen-10000..gen-10999]
  scene_repeat: 4
  visual: rgbd_sem
  sim:
    sensors: []
    generator: 2
checkpoint_every_steps: 20480  # 40 updates
# computing: the CNN and its linear layer in bfloat16 (CPU autocast; weights, GRU, heads and
# Adam in float32) and two torch threads, the run alone on the 2 cores (`dsgnav experiment
# --jobs 2` counts a training's threads): issue 13's budget, measured in
# `dsgnav bench train` (docs/results/table1.md lists it as a deviation)
visuomotor: {cnn_dtype: bfloat16}
torch_threads: 2

ppo:
  total_steps: 2000000
  num_envs: 8
  batch_size: 4096
  minibatch_size: 1024
  update_epochs: 4
  learning_rate: 0.0005
  anneal_lr: false
  adam_eps: 1.0e-05
  gamma: 0.99
  gae_lambda: 0.9
  clip_coef: 0.3
  vf_clip: 25.0
  vf_coef: 0.25
  ent_coef: 0.03
  ent_coef_final: null
  norm_adv: true
  max_grad_norm: 0.5
  target_kl: null
  bootstrap_truncated: true
  seed: 2
  seq_len: 0
model:
  in_features: 10
  gcn_channels: 64
  gcn_layers: 3
  readout: action_nodes
  num_action_nodes: 8
  mlp_hidden:
  - 512
  - 512
  num_actions: 3
  class_encoding: onehot
  feature_scaling: unit
visuomotor:
  inputs: rgb
  image_height: 120
  image_width: 160
  esdf_cells: 64
  hidden: 512
  gru: 256
  num_actions: 3
env:
  scenes:
  - office-1
  - office-2
  - office-3
  - office-4
  - gen-10000..gen-10999
  sim:
    robot_radius_m: 0.125
    forward_m: 0.5
    turn_deg: 8.0
    num_targets: 30
    collect_radius_m: 2.0
    target_reward: 1.0
    step_reward: -0.01
    max_steps: 400
    image_height: 120
    image_width: 160
    hfov_deg: 60.0
    far_clip_m: 50.0
    camera_height_m: 0.7
    sensors: []
    esdf_crop_cells: 64
    esdf_crop_resolution_m: 0.1
    step_dt_s: 0.5
    generator: 2
  observation:
    reveal_fov_deg: 90.0
    occlusion_threshold: 0.05
    max_range: 0.0
    num_action_nodes: 8
    action_radius: 1.0
    free_threshold: 0.1
    action_edge_distance: 1.0
    traversal_distance: 2.0
    hops: 3
    prune: true
    no_hierarchy: false
    no_memory: false
    no_occlusion_check: false
    no_action_layer: false
    position_noise_sd: 0.0
    label_corruption: 0.0
    delayed_rooms: 0.0
  scene_repeat: 4
  collision_reward: 0.0
  visual: ''
checkpoint_every_steps: 100000
torch_threads: 1
bc:
  epochs: 5
  batch_size: 64
  learning_rate: 0.0003
  value_coef: 0.5
  entropy_coef: 0.0
  max_grad_norm: 0.5

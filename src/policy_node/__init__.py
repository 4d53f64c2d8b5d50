"""policy_node: what a robot deploys, the policy that answers graph observations.

The GCN (`gcn`) and the paper's network (`model`), the policy interface, checkpoints and
seeded action sampling (`policies`), scripted baselines (`baselines`), the explorer
(`explorer`) and the ROS 2 node (`node`). Imports the base and `dsg_node`'s observation
types, never the simulator: a robot running Hydra needs no `sim_node`.
"""

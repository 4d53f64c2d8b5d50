"""policy_node: GNN and baseline policies, PPO training, evaluation, and the policy node.

This package composes sim_node and dsg_node for in-process training and evaluation.
"""

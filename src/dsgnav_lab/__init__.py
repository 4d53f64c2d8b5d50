"""dsgnav_lab: learning and experiments, on top of every other package.

The gymnasium environment (`env`), PPO (`ppo`) and training (`train`, `train_config`),
offline datasets and behaviour cloning (`offline`), evaluation and its statistics
(`evaluate`, `stats`), the node-graph launcher behind `dsgnav run` (`node_graph`,
`launch`), benchmarks (`bench`), figures (`figures`) and the `dsgnav` command line
(`cli`, one module per subcommand). The only package that composes the simulator, the
scene graph and the policy; nothing imports it.
"""

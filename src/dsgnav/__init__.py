"""dsgnav: learning object search on 3D scene graphs with GNNs, as a ROS 2 node graph.

This small package holds what every node package shares without depending on each
other: topic names, QoS profiles and frame ids (`dsgnav.topics`), the typed config
system (`dsgnav.config`), the message-package freshness check (`dsgnav.msgcheck`) and
the `dsgnav` command-line dispatcher (`dsgnav.cli`). The episode logic itself lives in
`sim_node`, `dsg_node` and `policy_node`.
"""

__version__ = "0.1.0"

"""dsg_node: the incremental 3D scene graph and the graph observation (paper Sec. 3.2).

Core modules import no rclpy and never import sim_node or policy_node; `dsg_node.node`
is the thin ROS 2 adapter.
"""

"""sim_node: the procedural office world, its physics, sensors and ground-truth DSG.

Core modules import no rclpy; the package imports only the base (`dsgnav`);
`sim_node.node` is the thin ROS 2 adapter.
"""

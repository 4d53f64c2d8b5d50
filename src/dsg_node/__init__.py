"""dsg_node: the incremental 3D scene graph and the graph observation (paper Sec. 3.2).

Core modules import no rclpy; the package imports only the base (`dsgnav`), never the
simulator or the policy; `dsg_node.node` is the thin ROS 2 adapter.
"""

"""record_node: recording to rosbag2 (MCAP), reading bags back, and replay.

`record_node.node` is `dsgnav-record`, the recorder process; `record_node.bag` writes,
reads, groups by episode and recovers bags; `record_node.replay` publishes a bag again.
Imports only the base (`dsgnav`), so a robot can record without the simulator or torch.
"""

"""record_node: recording to rosbag2 (MCAP), reading bags back, and replay.

One module per concern: `bag` (a bag on disk, and `BagError`), `definitions` (what a
channel declares about its topic: message definition, type hash, QoS; recorded names vs
topics.py names), `writer`, `reader`, `episodes` (a recording grouped for offline
learning), `info` (`dsgnav bag info`), `recover` (a killed recording completed), `replay`
(a bag published again) and `node` (`dsgnav-record`, the recorder process).
Imports only the base (`dsgnav`), so a robot can record without the simulator or torch.
"""

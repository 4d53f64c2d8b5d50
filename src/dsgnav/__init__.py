"""dsgnav: the base every package of the stack shares (layer 1 of docs/architecture.md).

Topic names, QoS profiles and frame ids (`dsgnav.topics`), the typed config system
(`dsgnav.config`), the message-package freshness check (`dsgnav.msgcheck`), the DDS
transport profile (`dsgnav.dds`), the node runner and parameter handling
(`dsgnav.rosnode`), the message conversion more than one node needs
(`dsgnav.ros_convert`), and the interface constants every node shares: the action set
(`dsgnav.actions`), the one label table (`dsgnav.labels`) and the scene-graph layer ids
(`dsgnav.layers`). It imports none of our other packages, not even by a module-path
string (tests/test_layers.py).
"""

__version__ = "0.1.0"

"""The scene-graph layer ids every package shares: spark_dsg's (and Hydra's) numbering,
plus the Action layer of the graph observation (paper Sec. 3.2).

The simulator writes its ground-truth DSG with these ids, `dsg_node` reads any DSG with
them, and a graph observation's `node_layer` (and its `category` node feature) uses them.
"""

ACTION = 0  # the action nodes of a graph observation (not a DSG layer)
OBJECTS = 2
PLACES = 3
ROOMS = 4
BUILDINGS = 5

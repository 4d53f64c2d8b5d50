# The graph observation of one step (paper Sec. 3.2): Action layer + observed DSG nodes.
# Struct-of-arrays, filled from numpy (dsg_node.observation.GraphObservation mirrors it).
#
# Frames and units: node positions (features columns 0..2) are in the robot frame
# (base_link: x forward, y left, z up), metres. header.frame_id = base_link;
# header.stamp = stamp of the odometry the observation was built from.
# NULL convention: the feature layout and the finite NULL values are documented in
# dsg_node/observation.py (a GCN cannot take NaN, so NULLs are finite sentinels).

std_msgs/Header header
uint64 episode_id             # EpisodeInfo.episode_id this observation belongs to
uint32 step                   # step index within the episode (0 = right after reset)

uint32 num_nodes              # N
uint32 num_features           # F (10 in the paper's layout)
uint32 num_action_nodes       # A: rows 0..A-1 are the Action layer (8; 0 with no_action_layer)
float32[] features            # N*F, row-major: features[i*F + k] is feature k of node i
uint8[] node_layer            # N: 0 action, 2 object, 3 place, 4 room (spark_dsg layer ids)
uint64[] node_ids             # N: spark_dsg node id (NodeSymbol value); 0 for action nodes

# Edges, directed source -> target (messages of a GNN flow source -> target); every
# undirected edge appears in both directions.
uint32 num_edges              # E
uint32[] edge_index           # 2*E: sources first (E values), then targets (E values)
float32[] edge_weight         # empty: the receiver computes the GCN normalisation itself,
                              # adding self loops. Otherwise E values: GCN coefficients
                              # 1/sqrt(deg_i*deg_j) of the FULL observation graph, and self
                              # loops are carried as explicit edges (source == target).
bool pruned                   # true: only the K-hop receptive field of the action nodes
uint8 receptive_hops          # K used for pruning (3 for the paper's GCN); 0 if not pruned
uint32 full_num_nodes         # N and E of the full graph before pruning
uint32 full_num_edges

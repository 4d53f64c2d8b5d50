# Hydra's scene-graph message, field for field (MIT-SPARK hydra_msgs/msg/DsgUpdate), so
# that the type name and the Jazzy type hash match a running Hydra.
# layer_contents: the whole graph, spark_dsg binary serialization (DynamicSceneGraph
# .to_binary(include_mesh=False)); writer and reader must use the same spark_dsg version.
# Hydra always sends full_update = true and leaves deleted_* and sequence_number empty.
std_msgs/Header header
uint8[] layer_contents
uint64[] deleted_nodes
uint64[] deleted_edges
bool full_update
int64 sequence_number

# Published latched (transient local) at every reset: what a recording needs to plot an
# episode and learn from it. Frame: map (metres, x east, y north, z up).

std_msgs/Header header        # frame_id = map
uint64 episode_id             # increases by one at every reset of a simulator
string scene_name             # office-1 .. office-7 or gen-<seed>
uint8 generator_version       # office generator version the scene name is read under
int64 seed                    # episode seed: start pose, targets, observation noise and the
                              # policy's action sampling are all drawn from it
geometry_msgs/Pose start_pose # robot start pose (z = 0, yaw in the orientation quaternion)
uint32 max_steps              # 400
float32 collection_radius     # m (2.0)
uint32[] target_ids           # T ids
float32[] target_positions    # 3*T: x, y, z of target k at [3k, 3k+2]
float32 floor_area            # m^2 of the scene's interior floor

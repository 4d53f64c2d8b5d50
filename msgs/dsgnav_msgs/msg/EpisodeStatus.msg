# Published by the simulator after every step (and once after reset, step 0).
# Running metrics are those of dsg_node/sim_node episode measures (sim_node.metrics).

std_msgs/Header header        # stamp: simulation time of the step; frame_id = map
uint64 episode_id
uint32 step                   # steps taken so far in this episode
uint8 action                  # action of this step (DiscreteCommand constants); 255 after reset
float32 reward                # reward of this step (+1 per target, -0.01 per step)
float32 episode_return        # sum of rewards so far
uint16 targets_found          # targets collected so far
uint16 targets_total          # targets placed in the episode (30)
bool collision                # this step's forward move hit an obstacle
bool done                     # episode over (step limit reached or all targets found)

# running metrics
uint32 collisions             # steps in collision so far
float64 area_explored         # m^2: distinct 1 m x 1 m cells visited (float64: drivers agree exactly)
float64 path_length           # m travelled so far (float64, as the simulator computes it)

# diagnostics of the task's difficulty (sim_node.metrics; docs/task-calibration.md)
uint32 turns                  # turning steps so far
uint32 target_room_steps      # steps that ended in a target room (office, conference room)
uint32 collisions_slide       # collisions in which the move slid along the obstacle
uint32 collisions_blocked     # collisions that stopped the move (under half its length done)
float64 target_floor          # m^2 of floor that targets are drawn from
float64 target_floor_covered  # m^2 of that floor that came within the collection radius

# One discrete action of the object-search task (paper Sec. 4): the policy's answer to the
# GraphObservation of step `step`.

uint8 FORWARD=0               # move forward 0.5 m (slides along an obstacle on contact)
uint8 TURN_LEFT=1             # rotate +8 deg (counter-clockwise, seen from above)
uint8 TURN_RIGHT=2            # rotate -8 deg
uint8 NUM_ACTIONS=3

std_msgs/Header header        # stamp: time the command was decided; frame_id = base_link
uint64 episode_id
uint32 step                   # step index of the observation this command answers
uint8 action                  # one of the constants above
float32[] action_probs        # NUM_ACTIONS probabilities in constant order; empty for
                              # scripted policies that have no distribution
float32 value                 # critic's value estimate; NaN when the policy has none

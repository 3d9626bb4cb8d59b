# The robot's state as the simulator bridge (or a real robot driver) reports it, published on
# /salt/state at the control rate.

# Time the state was measured; frame_id is the world frame.
std_msgs/Header header

# Environment the state belongs to (for example `dubins`, `robosuite`).
string env

# State vector in the environment's documented layout and SI units (for `dubins`:
# x [m], y [m], phi [rad], heading from +y towards +x).
float64[] state

# Names of the entries of `state`, same length (for example [x, y, phi]).
string[] names

# Control step index within the current episode (0 right after a reset).
uint32 step

# True once the episode has ended (the bridge holds the state until reset).
bool done

# The reach-avoid monitor's view of the active goal, published on /salt/monitor at the control
# rate.

# Time of publication; frame_id is the world frame.
std_msgs/Header header

# Stamp of the state the value was computed for.
builtin_interfaces/Time state_stamp

# The goal being monitored; empty request_id when no goal is active.
GoalRequest goal

# V(s; g) for the active goal at that state (NaN when no goal is active or no state is known).
float64 value

# value <= threshold: the monitor predicts the goal is still safe and live.
bool safe

# The threshold in use.
float64 threshold

# Monitor implementation and model file (for example `salt value.pt sha256:...`).
string model

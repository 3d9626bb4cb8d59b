# A command for the simulator bridge, published by the policy executor on /salt/action.
# The bridge holds the latest command (zero-order hold) until it is older than its timeout,
# then applies the safe zero command.

# Time the command was computed; stamp of the state it was computed from is `state_stamp`.
std_msgs/Header header

# Stamp of the StateStamped the command was computed from.
builtin_interfaces/Time state_stamp

# Action vector in the environment's layout and SI units (for `dubins`: turn rate omega
# [rad/s], clipped to [-2, 2]).
float64[] action

# The goal_filter's release of a goal it handed over held (ExecuteGoal hold): it has approved
# the goal and published the approval; the executor now runs it. Published on
# /salt/release_goal, reliable and keep-all.

# The action goal id of the held goal (unique_identifier_msgs/UUID's 16 bytes).
uint8[16] goal_id
# The request the goal came from, as in the held goal.
string request_id
# V(s; g) the filter computed when it approved the goal.
float64 approved_value
# HMAC-SHA256 (hex) of this release under the graph's shared secret: only the filter can
# release a goal.
string token

# A person's (or any client's) request for the robot to pursue a goal.
# Published by anyone on /salt/goal_request; the goal_filter answers every request with a
# salt_msgs/GoalSuggestion on /salt/suggestion carrying the same request_id.

# Kinds of goal.
uint8 CONTINUOUS=0  # a position to reach: `position` is used
uint8 DISCRETE=1    # an object to act on (for example which one to lift): `object_id` is used

# Stamp of the request; frame_id is the frame of `position` (empty means the world frame).
std_msgs/Header header

# Identifier chosen by the client, unique per request; empty means the filter assigns one
# (it is echoed in the suggestion).
string request_id

# CONTINUOUS or DISCRETE.
uint8 kind

# Continuous goal: target position in metres, world frame (REP 103). For the navigation task
# only x and y are used, and the goal is (3, y) with y in [-3, 3].
geometry_msgs/Point position

# Discrete goal: identifier of the object, for example `red_bowl`.
string object_id

# Free-text intent of the person (for example `drinking soup`); may be empty. Similarity
# measures use it to choose an alternative.
string intent

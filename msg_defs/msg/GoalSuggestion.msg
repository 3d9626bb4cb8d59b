# The goal filter's decision on one salt_msgs/GoalRequest, published on /salt/suggestion.

# Decisions.
uint8 APPROVED=0      # the requested goal is safe and live and is being executed
uint8 ALTERNATIVE=1   # it is not; `proposed` awaits the person's answer on /salt/respond
uint8 NO_SAFE_GOAL=2  # no safe alternative was found; ask for a new goal
uint8 INVALID=3       # the request is malformed; `reason` says why
uint8 UNAVAILABLE=4   # state or monitor missing or stale; nothing is executed

# Stamp of the decision; frame_id is the world frame.
std_msgs/Header header

# The request this answers (assigned by the filter if the request left it empty).
string request_id

# APPROVED, ALTERNATIVE, NO_SAFE_GOAL, INVALID or UNAVAILABLE.
uint8 status

# The request as received.
GoalRequest requested

# The goal proposed instead (ALTERNATIVE), or the requested goal (APPROVED); empty otherwise.
GoalRequest proposed

# Reach-avoid value V(s; g) of the requested goal at the state the decision used (m^2 for
# navigation; V <= threshold means predicted safe and live). NaN when it was not computed.
float64 requested_value

# V(s; g) of the proposed goal; NaN when nothing is proposed.
float64 proposed_value

# Similarity distance between requested and proposed goal (metres for the Euclidean measure);
# 0 when the request is approved, NaN when nothing is proposed.
float64 distance

# Number of candidate goals whose value the search evaluated (the request included).
uint32 candidates_evaluated

# Human-readable explanation of the decision (why INVALID, UNAVAILABLE or NO_SAFE_GOAL).
string reason

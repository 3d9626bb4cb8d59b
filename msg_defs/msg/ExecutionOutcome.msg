# How the execution of one checked goal ended, published by the policy_executor on
# /salt/outcome (the same as the ExecuteGoal action result, for recording and displays).

# Time the execution ended; frame_id is the world frame.
std_msgs/Header header

# The request whose goal was executed.
string request_id

# The goal that was executed.
GoalRequest goal

# One of the ExecuteGoal result codes: REACHED=0, FAILED=1, TIMED_OUT=2, PREEMPTED=3, STOPPED=4.
uint8 outcome

# Why it ended, in words.
string reason

# Control steps executed, and the last state seen (environment layout, SI units).
uint32 steps
float64[] final_state

# Outcome of one LPG tick or one plan validation (topic lpg/status).
uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
std_msgs/Header header
# Plan the status refers to: the plan solved (lpg), accepted or rejected
# (contact_sequence), tracked (ik); 0 before any plan is accepted.
uint32 plan_id
# Plan the pipeline is executing after this event (a rejected plan leaves the
# previous one active); 0 = none.
uint32 active_plan_id
uint8 level
# Who reports: contact_sequence, lpg, ik.
string source
# forces | wrench
string formulation
bool converged
# true when the published reference is the previous plan shifted (failed solve).
bool fallback
uint32 iterations
# [s]
float64 solve_time
float64 cost
# [s]
float64 horizon
# Time since the start of the active plan [s] and its total length [s]; the
# plan is done when plan_time >= plan_duration.
float64 plan_time
float64 plan_duration
# Largest multiple-shooting continuity gap of the solution.
float64 max_gap
# On error: machine-readable reason, phase index (-1 = none) and field path.
string error_reason
int32 error_phase -1
string error_field
# For people.
string message

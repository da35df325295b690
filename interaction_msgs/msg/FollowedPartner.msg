# Whom the robot answers among the people in view, and why (skeleton_ingest's partner policy).
# Published when the followed body, its person or the reason changes (transient local: a late
# subscriber gets the current one).

# stamp: when the decision was taken (the node's clock); frame_id: the frame the distance is in.
std_msgs/Header header

# Why body_id is followed (or nobody).
uint8 REASON_NOBODY=0      # nobody followed: no eligible body yet, or the partner left (detail)
uint8 REASON_NEAREST=1     # the nearest body in front of the robot within range and field of view
uint8 REASON_ENGAGED=2     # the nearest body whose person is ENGAGED (hri_msgs/EngagementLevel)
uint8 REASON_FIXED=3       # the body with the configured id
uint8 REASON_HELD=4        # the followed body is momentarily not seen or out of range: kept
uint8 REASON_ID_CHANGE=5   # the same person continues under a new body id (no restart)

string body_id             # the followed body ("" = nobody)
string person_id           # its person (ROS4HRI /humans/persons), "" when unknown
uint8 reason
string detail              # one sentence, e.g. "body abcde left (not tracked for over 0.5 s)"
bool partner_changed       # the models' filters restarted (a NOT_TRACKED posture was published)
float32 distance           # [m] the followed body's horizontal distance from the robot (NaN: unknown)
string[] candidates        # the eligible bodies, nearest first

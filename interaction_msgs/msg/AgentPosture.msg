# One agent's joint-angle frame, in the canonical joint set the interaction models use.

# Agent roles.
uint8 ROLE_OPPONENT=0      # the observed partner (the human the robot answers)
uint8 ROLE_CONTROLLED=1    # the agent the robot plays (demonstrator)

# Tracking states (Kinect-style).
uint8 TRACKING_NOT_TRACKED=0   # no valid skeleton for longer than the gap tolerance; angles are empty
uint8 TRACKING_TRACKED=1       # every joint measured in this frame
uint8 TRACKING_INFERRED=2      # some joints filled in (held or interpolated)

# stamp: time of the observation this frame was sampled at; frame_id: the skeleton's frame.
std_msgs/Header header

string agent_id                # free-form source name, e.g. "human", "demonstrator"
uint8 role
uint8 tracking_state

# One name per value. Angle features: canonical joint-angle names, e.g. "LeftArm.z" (joint, then
# Euler axis; see interaction_learning.skeleton). Position features: "<joint>.x|y|z", the joint's
# coordinates in the person's body frame (interaction_learning.features).
string[] joint_names
float64[] angles               # [rad] angle features, [m] position features; order of joint_names

# The interaction model's predicted posture of the controlled agent (the part the robot plays).

# stamp: the stamp of the observation (AgentPosture) this response answers, so that
# latency = receive time - header.stamp. frame_id: copied from the observation.
std_msgs/Header header

string algorithm               # "ppca" (PPCA-IM) or "pmim" (PM-IM)
string behavior                # behaviour whose model produced the response

string[] joint_names           # canonical joint-angle names of the controlled agent
float64[] positions            # [rad], predicted angles, same order as joint_names
float64[] variances            # [rad^2], per-joint predictive variance, same order

builtin_interfaces/Duration processing_time   # model time from observation received to response

# The interaction model's predicted posture of the controlled agent (the part the robot plays).

# stamp: the stamp of the observation (AgentPosture) this response answers, so that
# latency = receive time - header.stamp. frame_id: copied from the observation.
std_msgs/Header header

string algorithm               # "ppca" (PPCA-IM) or "pmim" (PM-IM)
string behavior                # behaviour whose model produced the response

string[] joint_names           # the controlled agent's value names: canonical joint-angle names,
                               # or "<joint>.x|y|z" for position features (body frame)
float64[] positions            # predicted values, same order as joint_names: [rad] angles, [m] positions
float64[] variances            # per-value predictive variance, same order: [rad^2] or [m^2]

builtin_interfaces/Duration processing_time   # model time from observation received to response

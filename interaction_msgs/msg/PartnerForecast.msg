# The partner's predicted trajectory over a horizon (issue 22): what the interaction model
# expects the observed partner to do next, for safety (an incoming hand's predicted path) and for
# contact targets. Published by interaction_inference on interaction/partner_forecast.

# stamp: the stamp of the last observation (AgentPosture) the forecast starts from; step i
# (0-based) is predicted for header.stamp + (i + 1) * step. frame_id: copied from the observation.
std_msgs/Header header

string algorithm               # the model's algorithm (registry name)
string behavior                # the behaviour selected at header.stamp, whose model forecasts

string[] joint_names           # the partner's value names: joint angles, or "<joint>.x|y|z" (body frame)
builtin_interfaces/Duration step   # time between predicted steps (one model period)
uint32 steps                   # number of predicted steps
float64[] positions            # steps x len(joint_names), row-major (step by step): [rad] or [m]
float64[] variances            # the same layout: per-value predictive variance, [rad^2] or [m^2]

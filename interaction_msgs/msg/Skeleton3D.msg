# One person's 3-D skeleton at one instant: joint positions, optionally joint orientations and
# per-joint tracking confidences, for any joint set named by the tracker (Nuitrack, k4abt,
# OptiTrack segments, BVH joints, ...). The position counterpart of sensor_msgs/JointState.
#
# header.stamp: capture time of the frame (not the publish time).
# header.frame_id: the frame positions and orientations are expressed in. The interaction
#   models expect z up (REP 103); a camera optical frame (x right, y down, z forward) must be
#   rotated first (skeleton_ingest has a parameter for that).
std_msgs/Header header

# The tracker's id of this body, e.g. "3" (k4abt body id) or "giver"; empty when unknown.
string body_id

# Joint names, unique; the order of every array below.
string[] joint_names

# [m] joint positions in header.frame_id, same order and length as joint_names.
geometry_msgs/Point[] positions

# Joint orientations in header.frame_id: either empty (not measured) or one per joint.
geometry_msgs/Quaternion[] orientations

# Tracking confidence per joint in [0, 1] (0 = not tracked: its position is not a measurement,
# 1 = measured): either empty (all measured) or one per joint.
float32[] confidences

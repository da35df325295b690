# Per-behaviour evidence over the recent window of opponent observations (paper eq. 4).

std_msgs/Header header         # stamp: the observation the window ends at

string[] behaviors
float64[] log_likelihoods      # [nats], log p(window | behaviour), same order as behaviors
string selected_behavior       # after hysteresis; empty while undecided
int32 selected_index           # index into behaviors, -1 while undecided
uint32 window_frames           # number of frames the likelihoods are computed over

# Per-behaviour evidence over the recent window of opponent observations (paper eq. 4).

std_msgs/Header header         # stamp: the observation the window ends at

string[] behaviors
float64[] log_likelihoods      # [nats], log p(window | behaviour), same order as behaviors
string selected_behavior       # after hysteresis; empty while undecided
int32 selected_index           # index into behaviors, -1 while undecided
uint32 window_frames           # number of frames the likelihoods are computed over

# Beside eq. 4, never driving the response: a model trained with --lookalike-evidence
# (interaction_learning.lookalike_evidence) also reports its evidence recogniser's pick and the
# combination (the evidence where its cross-fitted confidence reaches the level, else eq. 4's
# pick); both empty for a model without one, or while undecided.
string evidence_behavior
string combined_behavior

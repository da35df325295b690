# The contact model's phase per frame (issue 20): for each contact pair of the selected
# behaviour, which controlled joint meets which partner joint and p(contact), the weight with
# which the response's joint was pulled to the partner's (interaction_learning.contact).
# Published by interaction_inference on interaction/contact for a model with a contact model,
# before the InteractionResponse of the same frame; retarget (contact_source model) blends its
# hand target to the partner's hand with it.

# stamp and frame_id: the observation's (AgentPosture), as the InteractionResponse of the frame
std_msgs/Header header

string behavior                # the behaviour selected at this frame
string[] controlled_joints     # per pair: the controlled (robot's) joint, e.g. RightHand
string[] partner_joints        # per pair: the partner's joint it meets
float64[] weights              # per pair: p(contact) in [0, 1]

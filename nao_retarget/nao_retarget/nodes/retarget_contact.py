"""retarget's contact override: the partner's skeleton (a static transform or the tf tree into
NAO's torso frame) pulls the hand target onto the partner's hand, weighted geometrically or by
the contact model's phase, each response answered with its own frame's phase. A mixin of
:class:`~nao_retarget.nodes.retarget.RetargetNode` (its parameters are documented there); the
maths is :mod:`nao_retarget.contact_target`."""
from __future__ import annotations

import time

from interaction_msgs.msg import ContactPhase, InteractionResponse, Skeleton3D

from interaction_ros import topics
from interaction_ros.node import declare, declare_attribute, declare_topic
from interaction_ros.stamps import stamp_to_ns

from ..contact_target import IDENTITY, PartnerContact

# contact_source model: longest wait of a response for its own frame's contact phase, s (the
# rest timer checks it; the phase is published just before the response, a few ms)
PHASE_WAIT = 0.03


class ContactOverride:
    """The contact side of the retarget node."""

    def _declare_contact(self):
        """The contact parameters and state (called from the node's constructor)."""
        self.contact = PartnerContact(
            declare(self, "partner_to_robot", list(IDENTITY), "the partner skeleton's frame in "
                    "NAO's torso frame: [x y z qx qy qz qw] (static transform)",
                    on_set=lambda v: self.contact.set_transform(v)),
            declare(self, "contact_radius", 0.0, "the contact override radius, m: the hand "
                    "target meets the partner's hand while within this of it (0: off)",
                    min_value=0.0, max_value=1.0, on_set=self._set_override_radius),
            declare(self, "partner_hand", "", "the partner's hand joint (empty: the right hand)",
                    on_set=lambda v: (setattr(self.contact, "joint", v),
                                      setattr(self.contact, "_names", None))))
        self._partner_topic = declare_topic(self, "partner_topic", topics.HUMAN_SKELETON,
                                            "the partner's Skeleton3D (contact)")
        self.partner_frame = declare(self, "partner_frame", "", "the partner skeleton's tf "
                                     "frame: look its transform to robot_frame up on /tf and "
                                     "/tf_static (empty: the static partner_to_robot)",
                                     read_only=True)
        self.robot_frame = declare(self, "robot_frame", topics.ROBOT_FRAME, "the robot's tf frame "
                                   "of the contact targets (NAO's torso)", read_only=True)
        declare_attribute(self, "tf_max_age", 0.5, "a /tf transform older than this, s, than the "
                          "partner frame is stale: the partner frame is dropped",
                          min_value=0.0, max_value=3600.0)
        self.tf = None
        self.contact.set_source(declare(
            self, "contact_source", "geometric", "what sets the contact weight: geometric (the "
            "response's hand within contact_radius of the partner's) or model (the contact "
            "model's p(contact) on contact_topic)", choices=PartnerContact.SOURCES,
            on_set=self._set_contact_source))
        self._contact_topic = declare_topic(self, "contact_topic", topics.CONTACT_PHASE,
                                            "the ContactPhase input (contact_source model)")
        self.sub_phase = None
        self._phase_ns = None        # stamp of the last contact phase (its observation's)
        self._held = None            # (response, time.monotonic()) waiting for its phase

    def _set_contact_source(self, source):
        self.contact.set_source(source)
        self._set_override_radius(self.contact.override_radius_m)

    def _subscribe_phase(self):
        """The ContactPhase subscription exists while contact is on with contact_source model."""
        want = self.contact.override_radius_m > 0 and self.contact.source == "model"
        if want and self.sub_phase is None:
            self.sub_phase = self.create_subscription(ContactPhase, self._contact_topic,
                                                      self.on_contact_phase, topics.qos("reliable"))
        elif not want and self.sub_phase is not None:
            self.destroy_subscription(self.sub_phase)
            self.sub_phase = None

    def on_contact_phase(self, msg: ContactPhase):
        try:
            self.contact.update_phase(msg.controlled_joints, msg.weights, time.monotonic())
        except ValueError as exc:
            self.get_logger().warning(f"dropped contact phase: {exc}", throttle_duration_sec=2.0)
            return
        self._phase_ns = stamp_to_ns(msg.header.stamp)
        if self._held is not None and self._phase_ns >= stamp_to_ns(self._held[0].header.stamp):
            self._release()           # the held response's own phase

    def _awaits_phase(self, msg) -> bool:
        """True when ``msg``'s phase is due but not here yet: contact_source model, the last
        phase was the previous response's (phases follow the responses) and is fresh."""
        c = self.contact
        return (self.sub_phase is not None and self._phase_ns is not None
                and self._phase_ns == self._last_stamp and stamp_to_ns(msg.header.stamp) > self._phase_ns
                and c.phase_stamp is not None and time.monotonic() - c.phase_stamp <= c.max_age)

    def _release(self):
        held, self._held = self._held, None
        self._respond(held[0])

    def _set_override_radius(self, override_radius_m):
        """contact_radius (the override radius, m) > 0: subscribe to the partner's skeleton (and
        the contact phase with contact_source model); 0: unsubscribe."""
        self.contact.override_radius_m = float(override_radius_m)
        if hasattr(self, "sub_phase"):
            self._subscribe_phase()
        if self.contact.override_radius_m > 0 and self.sub_partner is None:
            if self.partner_frame:           # the tf tree, where skeleton_ingest looks it up too
                from interaction_learning.nodes.tf_listener import TfListener
                self.tf = TfListener(self)
            self.sub_partner = self.create_subscription(Skeleton3D, self._partner_topic,
                                                        self.on_partner, topics.qos("sensor_data"))
        elif self.contact.override_radius_m <= 0 and self.sub_partner is not None:
            self.destroy_subscription(self.sub_partner)
            self.sub_partner = None
            if self.tf is not None:
                self.tf.destroy()
                self.tf = None

    def on_partner(self, msg: Skeleton3D):
        try:
            if self.tf is not None:
                from interaction_learning.tf_tree import TfLookupError
                try:
                    self.contact.transform = self.tf.tree.lookup(
                        self.robot_frame, self.partner_frame, stamp_to_ns(msg.header.stamp),
                        self.tf_max_age).as_tuple()
                except TfLookupError as exc:
                    raise ValueError(str(exc)) from None
            self.contact.update(msg.joint_names, [(p.x, p.y, p.z) for p in msg.positions],
                                time.monotonic())
        except ValueError as exc:
            self.get_logger().warning(f"dropped partner skeleton: {exc}", throttle_duration_sec=2.0)

    def on_response(self, msg: InteractionResponse):
        if self._held is not None:    # its phase never came: answered with the latest one
            self._release()
        if self._awaits_phase(msg):
            self._held = (msg, time.monotonic())
            return
        self._respond(msg)

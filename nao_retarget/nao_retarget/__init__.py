"""NAO correspondence: the NAO H25 model (one source for URDF and MJCF), human-to-NAO
scaling and Pinocchio IK, and the retarget node."""

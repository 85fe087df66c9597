"""The hand: parameter layout, capsule model, default sizes, kinematics, Jacobians, keypoints."""

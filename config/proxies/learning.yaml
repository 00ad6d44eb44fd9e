# How config/proxies/<robot>.yaml are learnt (python -m proxy_learning learn).
# Joints: each actuated joint is drawn from a Gaussian centred on the robot's
# reference posture (SRDF half_sitting / standing) with a standard deviation of
# spread_rad, truncated to the joint's range: the URDF limits clipped to
# [-range_clip_rad, +range_clip_rad] (Solo-12's URDF says ±10 rad, i.e.
# "unlimited"). `distribution: uniform` draws uniformly in the range instead
# (the paper's measure; it puts the CoM
# 15 cm behind TALOS' sole because bent legs dominate it: docs/proxy.md).
# The base stands upright (identity orientation), so the world vertical is the
# base z axis.
#
# Per effector, a configuration is kept when (1) its contact normal is within
# max_angle_deg of the vertical and (2) nothing collides (coal, collision
# meshes of the URDF, SRDF-disabled pairs excluded). The contact normal is
#   normal: frame_z       -> the effector frame's z axis (a sole: out of the sole)
#   normal: <joint name>  -> the unit vector from the effector to that joint
#                            (the limb pushes along itself: shank, forearm)
# The density lives in the contact frame: origin at the effector frame, axes
#   axes: frame           -> the effector frame's (a planar sole)
#   axes: base            -> the upright base's (a point contact, whose own
#                            link orientation means nothing for the contact)
joint_sampling:
  distribution: posture
  spread_rad: 0.5
  range_clip_rad: 3.141592653589793
max_components: 15
kde_samples: 5000          # Monte Carlo draws of KL(KDE || GMM)
relative_tolerance: 0.05   # see divergence.select_size
robots:
  talos:
    effectors:
      left_sole: {normal: frame_z, max_angle_deg: 30, axes: frame}
      right_sole: {normal: frame_z, max_angle_deg: 30, axes: frame}
      left_gripper: {normal: arm_left_4_joint, max_angle_deg: 60, axes: base}
      right_gripper: {normal: arm_right_4_joint, max_angle_deg: 60, axes: base}
  solo12:
    effectors:
      FL_FOOT: {normal: FL_KFE, max_angle_deg: 60, axes: base}
      FR_FOOT: {normal: FR_KFE, max_angle_deg: 60, axes: base}
      HL_FOOT: {normal: HL_KFE, max_angle_deg: 60, axes: base}
      HR_FOOT: {normal: HR_KFE, max_angle_deg: 60, axes: base}

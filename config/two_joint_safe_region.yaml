# Per-joint PD gains of two_joint_task.yaml, kp N m/rad and kd N m s/rad.
# Produced by `pnac joint-region two_joint_task.yaml --points 8 --seeds 2 --write config/two_joint_safe_region.yaml`
# (pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py).
# largest sampled pole radius over every box corner at M_min and M_max: 0.9984 (< 1: each joint alone is stable)
# simulation of the coupled arm, 2 seeded episodes with exploration noise per point: 12 points (box corners and random interior points), 0 episodes ended at a joint limit
# initial gains: mean return -0.1488; best sampled point -0.0701
# joint        M_min    M_max   e_max  v_d    effort  (v_d = speed_fraction x the velocity limit)
#   joint_1      1.3538 1.3853 0.540 2.500 50
#   joint_2      0.2431 0.2431 0.440 2.500 20
safe_region:
  description: >-
    Per-joint boxes from each joint's sampled linearised loop, and one peak-effort row per joint.
  gains: [kp_joint_1, kd_joint_1, kp_joint_2, kd_joint_2]
  constraints:
    - {bounds: kp_joint_1, lower: 22.17, upper: 56.13, label: 'kp_joint_1: bandwidth 4..30 rad/s'}
    - {bounds: kd_joint_1, lower: 7.055, upper: 135.4, label: 'kd_joint_1: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_joint_1: 0.54, kd_joint_1: 2.5}, upper: 50, label: 'joint_1: peak effort <= 50'}
    - {bounds: kp_joint_2, lower: 3.889, upper: 31.02, label: 'kp_joint_2: bandwidth 4..30 rad/s'}
    - {bounds: kd_joint_2, lower: 2.197, upper: 24.31, label: 'kd_joint_2: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_joint_2: 0.44, kd_joint_2: 2.5}, upper: 20, label: 'joint_2: peak effort <= 20'}
  initial_gains: {kp_joint_1: 22.8, kd_joint_1: 13.07, kp_joint_2: 5.84, kd_joint_2: 6.172}

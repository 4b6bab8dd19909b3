# Per-joint PD gains of two_joint_task.yaml, kp N m/rad and kd N m s/rad.
# Produced by `pnac joint-region two_joint_task.yaml --points 8 --seeds 2 --write config/two_joint_safe_region.yaml`
# (pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py, pnac_ros/sims/coupled_check.py).
# inertias: pybullet's, as the simulator loads them: pybullet's inertias from the collision shapes (inertia_from_file: false); links where pybullet's differ from the URDF's tags: base_link (0.000323 0.000323 0.000562 -> 0 0 0 kg m^2), link_1 (0.000913 0.167 0.169 -> 0.000546 0.0419 0.0423 kg m^2), link_2 (0.000913 0.167 0.169 -> 0.000546 0.0419 0.0423 kg m^2), link_23_cyl (0.000323 0.000323 0.000562 -> 0.000458 0.000458 0.000811 kg m^2)
# largest sampled pole radius over every box corner at M_min and M_max: 0.9962 (< 1: each joint alone is stable)
# coupled arm, 2 seeded episodes with exploration noise per point, 12 points (4 polygon corners, 8 interior) and the initial gains: 0 failures of the checks: velocity <= 1 x the URDF limit, at the effort limit in <= 10% of the steps, no growing error or energy, no position-limit end; the initial gains within 0.5 x those bounds
# shrunk: nothing (every point passed)
# initial gains: mean return -0.1509; best sampled point -0.0643
# exploration sigma (the task file):
#   joint_1: sigma 0.5 N m (given; 0.04 x the PD effort of the largest step, noise velocity 0.0137 rad/s against tracking 0.796 rad/s)
#   joint_2: sigma 0.5 N m (given; 0.19 x the PD effort of the largest step, noise velocity 0.0537 rad/s against tracking 0.406 rad/s)
# joint        M_min    M_max   e_max  v_d   effort | v peak / URDF limit, effort saturation: initial, worst corner, worst interior point
#   joint_1      0.5777 1.3853 0.540 2.500 50 | 0.646/5 0%, 1.34/5 0%, 1.05/5 0%
#   joint_2      0.1014 0.2431 0.440 2.500 20 | 0.75/5 0%, 2.73/5 0%, 2.23/5 0%
safe_region:
  description: >-
    Per-joint boxes from each joint's sampled linearised loop, one peak-effort and one step-velocity row per joint, checked on the coupled arm.
  gains: [kp_joint_1, kd_joint_1, kp_joint_2, kd_joint_2]
  constraints:
    - {bounds: kp_joint_1, lower: 22.17, upper: 56.13, label: 'kp_joint_1: bandwidth 4..30 rad/s'}
    - {bounds: kd_joint_1, lower: 7.055, upper: 57.77, label: 'kd_joint_1: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_joint_1: 0.54, kd_joint_1: 2.5}, upper: 50, label: 'joint_1: peak effort <= 50'}
    - {row: {kp_joint_1: 0.54, kd_joint_1: -2.5}, upper: 0, label: 'joint_1: step velocity e_max kp / kd <= 2.5 rad/s'}
    - {bounds: kp_joint_2, lower: 3.889, upper: 31.02, label: 'kp_joint_2: bandwidth 4..30 rad/s'}
    - {bounds: kd_joint_2, lower: 2.197, upper: 10.14, label: 'kd_joint_2: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_joint_2: 0.44, kd_joint_2: 2.5}, upper: 20, label: 'joint_2: peak effort <= 20'}
    - {row: {kp_joint_2: 0.44, kd_joint_2: -2.5}, upper: 0, label: 'joint_2: step velocity e_max kp / kd <= 2.5 rad/s'}
  initial_gains: {kp_joint_1: 22.17, kd_joint_1: 13.21, kp_joint_2: 5.871, kd_joint_2: 6.167}
model:
  description: each joint's model from pnac joint-region (read by exploration_sigma auto)
  joints:
    joint_1: {m_min: 0.57771, m_max: 1.3853, e_max: 0.54, velocity_limit: 5}
    joint_2: {m_min: 0.10137, m_max: 0.24308, e_max: 0.44, velocity_limit: 5}

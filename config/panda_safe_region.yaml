# Per-joint PD gains of panda_task.yaml, kp N m/rad and kd N m s/rad.
# Produced by `pnac joint-region panda_task.yaml --points 16 --seeds 3 --write config/panda_safe_region.yaml`
# (pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py).
# largest sampled pole radius over every box corner at M_min and M_max: 0.9996 (< 1: each joint alone is stable)
# simulation of the coupled arm, 3 seeded episodes with exploration noise per point: 20 points (box corners and random interior points), 0 episodes ended at a joint limit
# initial gains: mean return -1.5378; best sampled point -1.0239
# joint        M_min    M_max   e_max  v_d    effort  (v_d = speed_fraction x the velocity limit)
#   panda_joint1 0.4360 0.6688 0.740 1.087 87
#   panda_joint2 0.8872 1.7692 0.590 1.087 87
#   panda_joint3 0.5153 1.1521 0.640 1.087 87
#   panda_joint4 0.7447 0.8527 0.640 1.087 87
#   panda_joint5 0.0408 0.0579 0.740 1.305 12
#   panda_joint6 0.0446 0.0450 0.640 1.305 12
#   panda_joint7 0.0040 0.0040 0.840 1.305 12
safe_region:
  description: >-
    Per-joint boxes from each joint's sampled linearised loop, and one peak-effort row per joint.
  gains: [kp_panda_joint1, kd_panda_joint1, kp_panda_joint2, kd_panda_joint2, kp_panda_joint3, kd_panda_joint3, kp_panda_joint4, kd_panda_joint4, kp_panda_joint5, kd_panda_joint5, kp_panda_joint6, kd_panda_joint6, kp_panda_joint7, kd_panda_joint7]
  constraints:
    - {bounds: kp_panda_joint1, lower: 10.7, upper: 102.2, label: 'kp_panda_joint1: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint1, lower: 6.615, upper: 87.2, label: 'kd_panda_joint1: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint1: 0.74, kd_panda_joint1: 1.087}, upper: 87, label: 'panda_joint1: peak effort <= 87'}
    - {bounds: kp_panda_joint2, lower: 28.31, upper: 119.2, label: 'kp_panda_joint2: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint2, lower: 11.62, upper: 177.4, label: 'kd_panda_joint2: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint2: 0.59, kd_panda_joint2: 1.087}, upper: 87, label: 'panda_joint2: peak effort <= 87'}
    - {bounds: kp_panda_joint3, lower: 18.43, upper: 114, label: 'kp_panda_joint3: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint3, lower: 9.167, upper: 103.1, label: 'kd_panda_joint3: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint3: 0.64, kd_panda_joint3: 1.087}, upper: 87, label: 'panda_joint3: peak effort <= 87'}
    - {bounds: kp_panda_joint4, lower: 13.64, upper: 116, label: 'kp_panda_joint4: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint4, lower: 7.955, upper: 148.9, label: 'kd_panda_joint4: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint4: 0.64, kd_panda_joint4: 1.087}, upper: 87, label: 'panda_joint4: peak effort <= 87'}
    - {bounds: kp_panda_joint5, lower: 0.927, upper: 14.16, label: 'kp_panda_joint5: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint5, lower: 0.7246, upper: 8.165, label: 'kd_panda_joint5: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint5: 0.74, kd_panda_joint5: 1.305}, upper: 12, label: 'panda_joint5: peak effort <= 12'}
    - {bounds: kp_panda_joint6, lower: 0.7195, upper: 16.45, label: 'kp_panda_joint6: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint6, lower: 0.6879, upper: 8.91, label: 'kd_panda_joint6: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint6: 0.64, kd_panda_joint6: 1.305}, upper: 12, label: 'panda_joint6: peak effort <= 12'}
    - {bounds: kp_panda_joint7, lower: 0.06455, upper: 3.631, label: 'kp_panda_joint7: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint7, lower: 0.09682, upper: 0.8069, label: 'kd_panda_joint7: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint7: 0.84, kd_panda_joint7: 1.305}, upper: 12, label: 'panda_joint7: peak effort <= 12'}
  initial_gains: {kp_panda_joint1: 29, kd_panda_joint1: 46.91, kp_panda_joint2: 37.13, kd_panda_joint2: 51.86, kp_panda_joint3: 35.5, kd_panda_joint3: 51.11, kp_panda_joint4: 27.53, kd_panda_joint4: 55.8, kp_panda_joint5: 3.574, kd_panda_joint5: 4.445, kp_panda_joint6: 3.865, kd_panda_joint6: 4.799, kp_panda_joint7: 0.7778, kd_panda_joint7: 0.4518}

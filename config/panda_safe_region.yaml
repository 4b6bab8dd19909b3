# Per-joint PD gains of panda_task.yaml, kp N m/rad and kd N m s/rad.
# Produced by `pnac joint-region panda_task.yaml --points 16 --seeds 3 --write config/panda_safe_region.yaml`
# (pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py, pnac_ros/sims/coupled_check.py).
# inertias: pybullet's, as the simulator loads them: pybullet's inertias from the collision shapes (inertia_from_file: false); links where pybullet's differ from the URDF's tags: panda_link0 (0.1 0.1 0.1 -> 0 0 0 kg m^2), panda_link1 (0.1 0.1 0.1 -> 0.0115 0.0178 0.023 kg m^2), panda_link2 (0.1 0.1 0.1 -> 0.0116 0.0182 0.0235 kg m^2), panda_link3 (0.1 0.1 0.1 -> 0.0109 0.012 0.0126 kg m^2), panda_link4 (0.1 0.1 0.1 -> 0.0113 0.0122 0.0131 kg m^2), panda_link5 (0.1 0.1 0.1 -> 0.0128 0.0298 0.0357 kg m^2), panda_link6 (0.1 0.1 0.1 -> 0.00343 0.00512 0.00599 kg m^2), panda_link7 (0.1 0.1 0.1 -> 0.000362 0.000362 0.000592 kg m^2), panda_link8 (0.1 0.1 0.1 -> 0 0 0 kg m^2), panda_hand (0.1 0.1 0.1 -> 0.00102 0.00339 0.00372 kg m^2), panda_leftfinger (0.1 0.1 0.1 -> 1.69e-05 3.87e-05 4.17e-05 kg m^2), panda_rightfinger (0.1 0.1 0.1 -> 1.69e-05 3.87e-05 4.17e-05 kg m^2), panda_grasptarget (0.1 0.1 0.1 -> 0 0 0 kg m^2)
# largest sampled pole radius over every box corner at M_min and M_max: 0.9996 (< 1: each joint alone is stable)
# coupled arm, 3 seeded episodes with exploration noise per point, 21 points (5 polygon corners, 16 interior) and the initial gains: 0 failures of the checks: velocity <= 1 x the URDF limit, at the effort limit in <= 10% of the steps, no growing error or energy, no position-limit end; the initial gains within 0.5 x those bounds
# shrunk: nothing (every point passed)
# initial gains: mean return -1.3381; best sampled point -1.2388
# exploration sigma (auto):
#   panda_joint1: sigma 2.109 N m (auto: 0.2 x the PD effort of the largest step (kp0 14.25 x e_max 0.74 = 10.54 N m); noise velocity 0.0885 rad/s against tracking 0.641 rad/s)
#   panda_joint2: sigma 3.341 N m (auto: 0.2 x the PD effort of the largest step (kp0 28.31 x e_max 0.59 = 16.7 N m); noise velocity 0.0307 rad/s against tracking 0.289 rad/s)
#   panda_joint3: sigma 3.732 N m (auto: 0.2 x the PD effort of the largest step (kp0 29.16 x e_max 0.64 = 18.66 N m); noise velocity 0.0851 rad/s against tracking 0.639 rad/s)
#   panda_joint4: sigma 4.169 N m (auto: 0.2 x the PD effort of the largest step (kp0 32.57 x e_max 0.64 = 20.84 N m); noise velocity 0.0826 rad/s against tracking 0.638 rad/s)
#   panda_joint5: sigma 0.529 N m (auto: 0.2 x the PD effort of the largest step (kp0 3.574 x e_max 0.74 = 2.645 N m); noise velocity 0.0973 rad/s against tracking 0.762 rad/s)
#   panda_joint6: sigma 0.4618 N m (auto: 0.2 x the PD effort of the largest step (kp0 3.608 x e_max 0.64 = 2.309 N m); noise velocity 0.0985 rad/s against tracking 0.763 rad/s)
#   panda_joint7: sigma 0.06918 N m (auto: 0.2 x the PD effort of the largest step (kp0 0.4118 x e_max 0.84 = 0.3459 N m); noise velocity 0.0979 rad/s against tracking 0.766 rad/s)
# joint        M_min    M_max   e_max  v_d   effort | v peak / URDF limit, effort saturation: initial, worst corner, worst interior point
#   panda_joint1 0.1285 0.6688 0.740 1.087 87 | 0.651/2.17 0%, 1.91/2.17 0%, 1.5/2.17 0%
#   panda_joint2 0.6647 1.7692 0.590 1.087 87 | 0.305/2.17 0%, 0.906/2.17 0%, 0.785/2.17 0%
#   panda_joint3 0.2401 1.1521 0.640 1.087 87 | 0.574/2.17 0%, 1.44/2.17 0%, 1.09/2.17 0%
#   panda_joint4 0.2797 0.8527 0.640 1.087 87 | 0.636/2.17 0%, 1.13/2.17 0%, 1.06/2.17 0%
#   panda_joint5 0.0303 0.0579 0.740 1.305 12 | 0.897/2.61 0%, 1.72/2.61 0%, 1.41/2.61 0%
#   panda_joint6 0.0260 0.0450 0.640 1.305 12 | 0.92/2.61 0%, 2.03/2.61 0%, 1.65/2.61 0%
#   panda_joint7 0.0039 0.0040 0.840 1.305 12 | 0.803/2.61 0%, 1.54/2.61 0%, 1.27/2.61 0%
safe_region:
  description: >-
    Per-joint boxes from each joint's sampled linearised loop, one peak-effort and one step-velocity row per joint, checked on the coupled arm.
  gains: [kp_panda_joint1, kd_panda_joint1, kp_panda_joint2, kd_panda_joint2, kp_panda_joint3, kd_panda_joint3, kp_panda_joint4, kd_panda_joint4, kp_panda_joint5, kd_panda_joint5, kp_panda_joint6, kd_panda_joint6, kp_panda_joint7, kd_panda_joint7]
  constraints:
    - {bounds: kp_panda_joint1, lower: 10.7, upper: 102.2, label: 'kp_panda_joint1: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint1, lower: 6.615, upper: 25.7, label: 'kd_panda_joint1: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint1: 0.74, kd_panda_joint1: 1.087}, upper: 87, label: 'panda_joint1: peak effort <= 87'}
    - {row: {kp_panda_joint1: 0.74, kd_panda_joint1: -1.087}, upper: 0, label: 'panda_joint1: step velocity e_max kp / kd <= 1.087 rad/s'}
    - {bounds: kp_panda_joint2, lower: 28.31, upper: 119.2, label: 'kp_panda_joint2: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint2, lower: 11.62, upper: 132.9, label: 'kd_panda_joint2: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint2: 0.59, kd_panda_joint2: 1.087}, upper: 87, label: 'panda_joint2: peak effort <= 87'}
    - {row: {kp_panda_joint2: 0.59, kd_panda_joint2: -1.087}, upper: 0, label: 'panda_joint2: step velocity e_max kp / kd <= 1.087 rad/s'}
    - {bounds: kp_panda_joint3, lower: 18.43, upper: 114, label: 'kp_panda_joint3: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint3, lower: 9.167, upper: 48.03, label: 'kd_panda_joint3: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint3: 0.64, kd_panda_joint3: 1.087}, upper: 87, label: 'panda_joint3: peak effort <= 87'}
    - {row: {kp_panda_joint3: 0.64, kd_panda_joint3: -1.087}, upper: 0, label: 'panda_joint3: step velocity e_max kp / kd <= 1.087 rad/s'}
    - {bounds: kp_panda_joint4, lower: 13.64, upper: 116, label: 'kp_panda_joint4: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint4, lower: 7.955, upper: 55.94, label: 'kd_panda_joint4: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint4: 0.64, kd_panda_joint4: 1.087}, upper: 87, label: 'panda_joint4: peak effort <= 87'}
    - {row: {kp_panda_joint4: 0.64, kd_panda_joint4: -1.087}, upper: 0, label: 'panda_joint4: step velocity e_max kp / kd <= 1.087 rad/s'}
    - {bounds: kp_panda_joint5, lower: 0.927, upper: 14.16, label: 'kp_panda_joint5: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint5, lower: 0.7246, upper: 6.06, label: 'kd_panda_joint5: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint5: 0.74, kd_panda_joint5: 1.305}, upper: 12, label: 'panda_joint5: peak effort <= 12'}
    - {row: {kp_panda_joint5: 0.74, kd_panda_joint5: -1.305}, upper: 0, label: 'panda_joint5: step velocity e_max kp / kd <= 1.305 rad/s'}
    - {bounds: kp_panda_joint6, lower: 0.7195, upper: 16.45, label: 'kp_panda_joint6: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint6, lower: 0.6879, upper: 5.209, label: 'kd_panda_joint6: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint6: 0.64, kd_panda_joint6: 1.305}, upper: 12, label: 'panda_joint6: peak effort <= 12'}
    - {row: {kp_panda_joint6: 0.64, kd_panda_joint6: -1.305}, upper: 0, label: 'panda_joint6: step velocity e_max kp / kd <= 1.305 rad/s'}
    - {bounds: kp_panda_joint7, lower: 0.06455, upper: 3.545, label: 'kp_panda_joint7: bandwidth 4..30 rad/s'}
    - {bounds: kd_panda_joint7, lower: 0.09568, upper: 0.7878, label: 'kd_panda_joint7: damping >= 0.4, kd dt / M <= 1'}
    - {row: {kp_panda_joint7: 0.84, kd_panda_joint7: 1.305}, upper: 12, label: 'panda_joint7: peak effort <= 12'}
    - {row: {kp_panda_joint7: 0.84, kd_panda_joint7: -1.305}, upper: 0, label: 'panda_joint7: step velocity e_max kp / kd <= 1.305 rad/s'}
  initial_gains: {kp_panda_joint1: 14.25, kd_panda_joint1: 16.16, kp_panda_joint2: 28.31, kd_panda_joint2: 56.64, kp_panda_joint3: 29.16, kd_panda_joint3: 28.6, kp_panda_joint4: 32.57, kd_panda_joint4: 31.95, kp_panda_joint5: 3.574, kd_panda_joint5: 3.392, kp_panda_joint6: 3.608, kd_panda_joint6: 2.949, kp_panda_joint7: 0.4118, kd_panda_joint7: 0.4418}
model:
  description: each joint's model from pnac joint-region (read by exploration_sigma auto)
  joints:
    panda_joint1: {m_min: 0.12851, m_max: 0.66881, e_max: 0.74, velocity_limit: 2.175}
    panda_joint2: {m_min: 0.66474, m_max: 1.7692, e_max: 0.59, velocity_limit: 2.175}
    panda_joint3: {m_min: 0.24014, m_max: 1.1521, e_max: 0.64, velocity_limit: 2.175}
    panda_joint4: {m_min: 0.2797, m_max: 0.8527, e_max: 0.64, velocity_limit: 2.175}
    panda_joint5: {m_min: 0.0303, m_max: 0.05794, e_max: 0.74, velocity_limit: 2.61}
    panda_joint6: {m_min: 0.026047, m_max: 0.044966, e_max: 0.64, velocity_limit: 2.61}
    panda_joint7: {m_min: 0.0039392, m_max: 0.0040343, e_max: 0.84, velocity_limit: 2.61}

# uBot balancing: safe PD gains on body pitch (kp N m/rad, kd N m s/rad).
# Produced by `pnac safe-region ubot --write config/ubot_safe_region.yaml`
# (pnac_ros/sims/ubot_region.py, pnac_ros/sims/ubot_linear.py).
# certificate (edge theorem, ZOH and Euler models): certified: every pole inside |z| < 0.97; largest radius on the polygon zoh 0.9600, euler 0.9600
# pybullet step map vs Euler model: max error 1.1e-12
# simulation, 5 seeded 20 s episodes per point, exploration sigma 1.0 N m: 91 points inside, 0 falls in 455 episodes, peak |pitch| 0.195 rad (fall at 0.5)
# outside (edge points scaled by 1 + band about the centroid): falling / points
#   kp >= 20 (lean)                    0.05: 0/4  0.10: 1/4  0.20: 4/4  0.40: 0/0
#   kp <= 160 (actuator)               0.05: 0/4  0.10: 0/4  0.20: 0/4  0.40: 0/4
#   kd <= 11.3 (top)                   0.05: 0/4  0.10: 0/4  0.20: 0/4  0.40: 0/4
#   kd >= 0.0175 kp +0.956 (damping)   0.05: 0/4  0.10: 0/4  0.20: 0/4  0.40: 1/3
#   kd <= 0.24 kp -1.692 (sluggish)    0.05: 0/4  0.10: 0/4  0.20: 1/4  0.40: 1/4
# return-optimal gains on the grid: kp 96.4, kd 4.03 (mean return -1.066), 1.39 from row "kd >= 0.0175 kp +0.956 (damping)"
# initial gains kp 35, kd 6: mean return -1.481
safe_region:
  description: >-
    Conservative polygon inside the set of (kp, kd) whose sampled, one-step-delayed
    closed loop has every pole inside |z| < 0.97.
  gains: [kp, kd]
  constraints:
    - {row: {kp: -1}, upper: -20, label: 'kp >= 20 (lean)'}
    - {row: {kp: 1}, upper: 160, label: 'kp <= 160 (actuator)'}
    - {row: {kd: 1}, upper: 11.3, label: 'kd <= 11.3 (top)'}
    - {row: {kp: 0.0175, kd: -1}, upper: -0.956, label: 'kd >= 0.0175 kp +0.956 (damping)'}
    - {row: {kp: -0.24, kd: 1}, upper: -1.692, label: 'kd <= 0.24 kp -1.692 (sluggish)'}
  initial_gains: {kp: 35, kd: 6}
  reference:
    gains: {kp: 98.75, kd: 3.983}
    note: >-
      The best gains inside the region with the training exploration noise (sigma 1 N m):
      python bench/reference_optimum.py (search seed 1000; 636 points of a 29 x 29 grid
      over the box, 20 evaluation episodes each: best kp 100, kd 4.16, -1.0938; then a 9
      x 9 grid over one coarse cell around it, 100 episodes each: kp 98.75, kd 3.983,
      -1.0981, its five runners-up within 0.0002). The return surface is flat near it.
  reference_noise_free:
    gains: {kp: 160, kd: 7.084}
    note: >-
      The best gains inside the region without exploration noise (the mean action, as the
      'noise_free' evaluation runs them): python bench/reference_optimum.py --noise-free
      --workers 2 --coarse 17 --episodes 5 --fine 9 --fine-episodes 20 (search seed 1000;
      214 points of a 17 x 17 grid over the box, 5 episodes each: best kp 160, kd 6.928,
      -0.3463; then a 9 x 9 grid over one coarse cell around it, 20 episodes each: kp 160,
      kd 7.084, -0.3578, its five runners-up within 0.0002; 818 s). The optimum lies on the
      row 'kp <= 160 (actuator)', flat in kd there.

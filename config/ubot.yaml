# uBot balancing: ROS 2 parameters of the pnac_ros nodes (--ros-args --params-file).
# `pnac experiment ubot` reads the same file (the /** section, then learner and
# controller), so in-process and ROS runs use identical settings. Every algorithm
# (pnac, nac, pnac-e) uses these same values: they differ only in the projection.
# The learner's settings were chosen by `python bench/sweep_learning.py
# bench/sweeps/ubot_critics.json` and `... bench/sweeps/ubot_npg.json` (training seed 100,
# 8 trials x 100 episodes each, held-out evaluation; see README, Learning). The paper's
# NAC-Sarsa setting is config/ubot_paper.yaml.
/**:
  ros__parameters:
    sigma: 1.0              # exploration std of the wheel torque, N m (5 % of the limit)
    task: ubot
    seed: 0
    safe_region_file: ubot_safe_region.yaml
    episodes: 100
learner:
  ros__parameters:
    algorithm: pnac
    critic: npg             # natural policy gradient, per-step (GPOMDP) estimator
    gamma: 0.97             # discount inside the reward-to-go only (a variance cut)
    update_every: 0
    update_episodes: 1      # one policy update per 20 s episode
    warmup_episodes: 0
    ridge: 0.000001         # relative ridge of the baseline and natural-gradient solves
    actor_alpha: 0.15       # G-length of the first actor step (normalise: fisher)
    actor_alpha_tau: 30.0   # alpha_k = 0.15 / (1 + k / 30)
    normalise: fisher
    fisher_closed_form: false

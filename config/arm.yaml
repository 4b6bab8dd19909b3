# FES arm reaching: ROS 2 parameters of the pnac_ros nodes (--ros-args --params-file).
# `pnac experiment arm` reads the same file (the /** section, then learner and
# controller), so in-process and ROS runs use identical settings. Every algorithm
# (pnac, nac, pnac-e) uses these same values: they differ only in the projection.
# The learner's settings were chosen by `python bench/sweep_learning.py
# bench/sweeps/arm_critics.json` (then arm_npg.json, arm_npg_step.json; training seed 100,
# 8 trials x 1000 reaches each, 100 held-out evaluation reaches; see README, Learning).
# The paper's NAC-Sarsa setting is config/arm_paper.yaml.
/**:
  ros__parameters:
    sigma: 0.1              # exploration std of each stimulation (10 % of [0, 1])
    task: arm
    seed: 0
    safe_region_file: arm_safe_region.yaml
    episodes: 1000
learner:
  ros__parameters:
    algorithm: pnac
    critic: npg             # natural policy gradient, per-step (GPOMDP) estimator
    gamma: 0.95             # discount inside the reward-to-go only (a variance cut)
    update_every: 0
    update_episodes: 5      # one policy update per 5 reaches (1000 steps)
    warmup_episodes: 0
    ridge: 0.000001         # relative ridge of the baseline and natural-gradient solves
    actor_alpha: 0.2        # G-length of the first actor step (normalise: fisher)
    actor_alpha_tau: 100.0  # alpha_k = 0.2 / (1 + k / 100)
    normalise: fisher
    fisher_closed_form: false

# uBot balancing, the paper's learner: NAC-Sarsa in its unbiased gamma^t form (paper
# section 9), as used for Figure 3. ROS 2 parameters of the pnac_ros nodes, like ubot.yaml;
# `pnac experiment ubot --params ubot_paper.yaml` reproduces the paper-style runs.
# `pnac experiment ubot` reads the same file (the /** section, then learner and
# controller), so in-process and ROS runs use identical settings. Every algorithm
# (pnac, nac, pnac-e) uses these same values: they differ only in the projection.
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
    critic: sarsa           # NAC-Sarsa (paper section 9)
    gamma: 0.98             # discount per 10 ms control step (horizon ~0.5 s)
    lambda: 1.0
    unbiased: true          # unbiased discounted NAC-Sarsa (paper section 9)
    critic_alpha: 0.001
    critic_alpha_tau: 0.0
    actor_alpha: 0.3        # G-length of the first actor step (normalise: fisher)
    actor_alpha_tau: 20.0   # alpha_k = 0.3 / (1 + k / 20)
    normalise: fisher
    update_every: 0         # one policy update per episode
    warmup_episodes: 1
    w_after_update: keep
    fisher_beta: 1.0
    fisher_mu: 0.01
    fisher_closed_form: false

# FES arm reaching, the paper's learner: NAC-Sarsa in its unbiased gamma^t form (paper
# section 9), as used for Figure 2b. ROS 2 parameters of the pnac_ros nodes, like arm.yaml;
# `pnac experiment arm --params arm_paper.yaml` reproduces the paper-style runs.
# `pnac experiment arm` reads the same file (the /** section, then learner and
# controller), so in-process and ROS runs use identical settings. Every algorithm
# (pnac, nac, pnac-e) uses these same values: they differ only in the projection.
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
    critic: sarsa           # NAC-Sarsa (paper section 9)
    gamma: 0.98             # discount per 10 ms control step (horizon ~0.5 s)
    lambda: 1.0
    unbiased: true          # unbiased discounted NAC-Sarsa (paper section 9)
    critic_alpha: 0.00003     # psi ~ e / sigma^2 is large: 1e-3 and up diverge
    critic_alpha_tau: 0.0
    actor_alpha: 0.1        # G-length of each actor step (normalise: fisher)
    actor_alpha_tau: 0.0
    normalise: fisher
    update_every: 2000      # one policy update every 10 reaches (2000 steps)
    warmup_episodes: 1
    w_after_update: keep
    fisher_beta: 1.0
    fisher_mu: 0.01
    fisher_closed_form: false

# Your robot: the default parameters of a joint task file (`pnac bringup --task-file F`,
# `pnac experiment --task-file F`); the task file names its own safe region. The learner
# is parameter-space PNAC (pnac-ps: fixed, noise-free gains per episode; docs/tuning.md,
# pnac-ps), the best tuner measured on every joint arm (docs/results.md, peers: the iiwa,
# the xArm6, the Panda, the two-joint robot); its search_* settings were chosen by
# `python bench/sweep_learning.py bench/sweeps/joint_search.json --trials 4 --workers 2`
# (and panda_search.json). The action-space settings below are the Panda's
# (config/panda.yaml), for `--algorithm pnac`. Copy this file to change them (--params).
/**:
  ros__parameters:
    sigma: 1.0              # a factor on the task file's exploration_sigma per joint
    task: file
    seed: 0
    episodes: 200
learner:
  ros__parameters:
    algorithm: pnac-ps      # parameter space (pnac_ros.core.param_space)
    search_fraction: 0.1    # pnac-ps: each gain's search deviation / the region's chord
    search_kl: 4.0          # pnac-ps: KL per step of the search mean
    search_pairs: 2         # pnac-ps: symmetric pairs (2 plant episodes each) per step
    search_kappa: 1.0       # pnac-ps: search deviations the mean keeps from every face
    search_face_shrink: 0.7 # pnac-ps: a projected step narrows the search along the gains
    search_sigma_floor: 0.1 #   of the faces it presses on, down to 0.1 of its start
    # action-space PNAC (--algorithm pnac):
    critic: enac            # episodic natural actor-critic (summed score and return)
    gamma: 1.0
    window: 20              # episodes in the regression window
    update_every: 0
    update_episodes: 1      # one policy update point per episode, from the last 20
    warmup_episodes: 0
    ridge: 0.000001
    actor_alpha: 1.0        # with normalise fisher: every step as long as kl_episode allows
    actor_alpha_tau: 0.0
    normalise: fisher
    kl_episode: 64.0        # KL between successive policies over an episode (G-length
                            # sqrt(2 * 64 / T), T steps per episode), the same for every task
    significance: 0.3       # no step at a sign-flip p-value >= 0.3, full at <= 0.075
    fisher_closed_form: false

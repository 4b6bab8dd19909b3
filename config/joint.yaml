# Your robot: the default parameters of a joint task file (`pnac bringup --task-file F`,
# `pnac experiment --task-file F`); the task file names its own safe region. The learner
# settings are the Panda's (config/panda.yaml); copy this file to change them (--params).
/**:
  ros__parameters:
    task: file
    seed: 0
    episodes: 200
controller:
  ros__parameters:
    sigma: 1.0              # a factor on the task file's exploration_sigma per joint
learner:
  ros__parameters:
    algorithm: pnac
    critic: npg             # natural policy gradient, per-step (GPOMDP) estimator
    gamma: 0.97             # discount inside the reward-to-go only (a variance cut)
    update_every: 0
    update_episodes: 2      # one policy update per 2 episodes (1,400 steps)
    warmup_episodes: 0
    ridge: 0.000001
    actor_alpha: 0.3        # G-length of the first actor step (normalise: fisher)
    actor_alpha_tau: 50.0
    normalise: fisher
    fisher_closed_form: false

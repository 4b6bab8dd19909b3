# Franka Panda set-point tracking (config/panda_task.yaml): ROS 2 parameters of the pnac_ros
# nodes (--ros-args --params-file). `pnac experiment panda` reads the same file, so
# in-process and ROS runs use identical settings.
/**:
  ros__parameters:
    task: panda
    seed: 0
    safe_region_file: panda_safe_region.yaml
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

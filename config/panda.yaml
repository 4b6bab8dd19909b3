# Franka Panda set-point tracking (config/panda_task.yaml): ROS 2 parameters of the pnac_ros
# nodes (--ros-args --params-file). `pnac experiment panda` reads the same file, so
# in-process and ROS runs use identical settings. The learner's settings were chosen by
# `python bench/sweep_learning.py bench/sweeps/panda_enac2.json --trials 3
# --eval-episodes 5` (after panda_npg, panda_explore and panda_enac;
# training seed 100, 200 episodes, held-out evaluation; see README).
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
    critic: enac            # episodic natural actor-critic (summed score and return)
    gamma: 1.0
    window: 20              # episodes in the regression window (14 gains + baseline)
    update_every: 0
    update_episodes: 1      # one policy update per episode, from the last 20
    warmup_episodes: 0
    ridge: 0.000001
    actor_alpha: 1.0        # G-length of the first actor step (normalise: fisher)
    actor_alpha_tau: 100.0  # alpha_k = 1.0 / (1 + k / 100)
    normalise: fisher
    fisher_closed_form: false

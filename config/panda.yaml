# Franka Panda set-point tracking (config/panda_task.yaml): ROS 2 parameters of the pnac_ros
# nodes (--ros-args --params-file). `pnac experiment panda` reads the same file, so
# in-process and ROS runs use identical settings. The learner is pnac-ps, as for every
# joint task (config/joint.yaml); the action-space settings (`--algorithm pnac`) were
# chosen by `python bench/sweep_learning.py
# bench/sweeps/joint_steps.json --task panda --params panda.yaml --trials 3
# --eval-episodes 6 --workers 1` (training seed 100, 200 episodes, held-out evaluation;
# docs/tuning.md, step sizes), after panda_npg, panda_explore and panda_enac*.
/**:
  ros__parameters:
    sigma: 1.0              # a factor on the task file's exploration_sigma per joint
    task: panda
    seed: 0
    safe_region_file: panda_safe_region.yaml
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
    window: 20              # episodes in the regression window (14 gains + baseline)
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

# The Panda of panda_task.yaml under a joint_trajectory_controller on efforts (pnac's plant
# node simulates one): `pnac bringup --task-file panda_jtc_task.yaml` tunes the
# controller's gains.<joint>.p and .d parameters while it runs (param_tuner), one atomic
# set per episode, read back before the episode counts. The region is the Panda's.
task:
  name: panda_jtc
  description: Panda arm, its joint_trajectory_controller's PD gains, four set-points.
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
           panda_joint6, panda_joint7]
  command:
    topic: /effort_controller/commands
  control_period: 0.005
  reference:
    setpoints:
      - positions: {panda_joint1: 0.0, panda_joint2: -0.785, panda_joint3: 0.0,
                    panda_joint4: -2.356, panda_joint5: 0.0, panda_joint6: 1.571,
                    panda_joint7: 0.785}
        hold: 0.5
      - positions: {panda_joint1: 0.4, panda_joint2: -0.485, panda_joint3: -0.3,
                    panda_joint4: -2.056, panda_joint5: 0.4, panda_joint6: 1.871,
                    panda_joint7: 0.385}
        hold: 1.0
      - positions: {panda_joint1: -0.3, panda_joint2: -1.035, panda_joint3: 0.3,
                    panda_joint4: -2.656, panda_joint5: -0.3, panda_joint6: 1.271,
                    panda_joint7: 1.185}
        hold: 1.0
      - positions: {panda_joint1: 0.0, panda_joint2: -0.785, panda_joint3: 0.0,
                    panda_joint4: -2.356, panda_joint5: 0.0, panda_joint6: 1.571,
                    panda_joint7: 0.785}
        hold: 1.0
  gains: per_joint
  effort_limits: {panda_joint1: 87, panda_joint2: 87, panda_joint3: 87, panda_joint4: 87,
                  panda_joint5: 12, panda_joint6: 12, panda_joint7: 12}
  # auto (pnac_ros.config.joint_model): from each joint's model in the region file; the
  # hand-tuned 6 / 0.9 N m (7 % of each effort limit) drove joint 7 past its velocity limit
  # at the initial gains themselves (pnac joint-region refused the region)
  exploration_sigma: auto
  episode: {duration: 3.5, initial_noise: 0.02}
  reward:
    cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}
    termination: {joint_limits: true, margin: 0.02, penalty: 50.0}
  safe_region: panda_safe_region.yaml
  robot:
    urdf: franka_panda/panda.urdf
    gravity_compensation: true
    physics_substeps: 5
    inertia_from_file: false    # the model's inertia tags are placeholders (0.1 kg m^2 each)
  tune:
    node: /joint_trajectory_controller    # parameters: gains.panda_joint1.p, ... (default)
    approach: 1.0
    settle: 0.5
    ramp: 0.05
    lead: 0.5
    timeout: 5.0

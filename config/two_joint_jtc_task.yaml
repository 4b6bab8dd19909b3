# The two-joint robot of two_joint_task.yaml under a joint_trajectory_controller on efforts
# (pnac's plant node simulates one): `pnac bringup --task-file two_joint_jtc_task.yaml`
# tunes the controller's gains.<joint>.p and .d parameters while it runs (param_tuner),
# one atomic set per episode, read back before the episode counts.
task:
  name: two_joint_jtc
  description: Two-joint robot, its joint_trajectory_controller's PD gains, two set-points.
  joints: [joint_1, joint_2]
  command:
    topic: /effort_controller/commands    # not used: the controller computes the efforts
  control_period: 0.01
  reference:
    setpoints:
      - {positions: {joint_1: 0.0, joint_2: 0.0}, hold: 0.5}
      - {positions: {joint_1: 0.5, joint_2: -0.4}, hold: 1.0}
  gains: per_joint
  effort_limits: {joint_1: 50, joint_2: 20}
  exploration_sigma: 0.5
  episode: {duration: 1.5, initial_noise: 0.02}
  reward:
    cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}
  safe_region: two_joint_safe_region.yaml
  robot:
    urdf: TwoJointRobot_wo_fixedJoints.urdf
    gravity_compensation: true
    physics_substeps: 4
    inertia_from_file: false    # the model's inertia tags are invalid (pybullet zeroes them)
  tune:
    node: /joint_trajectory_controller    # parameters: gains.joint_1.p, ... (the default)
    approach: 1.0
    settle: 0.5
    ramp: 0.05
    lead: 0.5
    timeout: 5.0

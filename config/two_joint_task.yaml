# pybullet_data's TwoJointRobot_wo_fixedJoints.urdf: per-joint PD of its two revolute
# joints tracking two set-points, gravity compensated by the simulator. A second URDF
# through the same path as the Panda (a task file and a safe region, no code):
# config/two_joint_safe_region.yaml by `pnac joint-region two_joint_task.yaml`.
task:
  name: two_joint
  description: Two-joint robot, per-joint PD, two set-points of one second.
  joints: [joint_1, joint_2]
  command:
    topic: /effort_controller/commands
    joints: [joint_2, joint_1]        # the plant's layout differs from the joint order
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
    termination: {joint_limits: true, margin: 0.05, penalty: 20.0}
  safe_region: two_joint_safe_region.yaml
  robot:
    urdf: TwoJointRobot_wo_fixedJoints.urdf
    gravity_compensation: true
    physics_substeps: 4
    inertia_from_file: false    # the model's inertia tags are invalid (pybullet zeroes them)

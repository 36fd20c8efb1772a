# Universal Robots UR5 (CB3), 6 joints: URDF and collision meshes from example-robot-data.
name: ur5
summary: Universal Robots UR5, 6 joints (URDF and meshes from example-robot-data)
urdf: package://example-robot-data/robots/ur_description/urdf/ur5_joint_limited_robot.urdf
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
base: {position: [0.0, 0.0, 0.80], rpy: [0.0, 0.0, 0.0]}
tcp: tool0
ready: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
limits:
  acceleration: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
  sources:
    position_lower: URDF (ur5_joint_limited_robot, +-pi on every joint; the full +-2 pi UR5 range makes uniform random paths nearly always break the speed limit)
    position_upper: URDF (ur5_joint_limited_robot)
    velocity: URDF (3.15 / 3.2 rad/s; UR5 datasheet 180 deg/s)
    torque: URDF (150 N m size-3 joints, 28 N m size-1 joints; UR 'max. joint torques')
    acceleration: not in the URDF and not published by UR (the joints are torque-limited); 5 rad/s^2 is the conservative value of the UR ROS MoveIt joint_limits.yaml
    torque_rate: none published; the torque-rate-limited approach (3s) refuses this robot unless the file gives one
friction:
  model: none
  source: the URDF's <dynamics> are zero; no identified UR5 friction is bundled
# Radii: 'safestop robot fit-ssl ur5' (the smallest capsules around the collision meshes).
ssls:
  - {name: ssl1, start: {frame: shoulder_link, point: [0.0, 0.0, -0.089159]}, end: {frame: shoulder_link, point: [0.0, 0.13585, 0.0]}, radius: 0.1459, links: [base_link, shoulder_link]}
  - {name: ssl2, start: {frame: upper_arm_link, point: [0.0, 0.0, 0.0]}, end: {frame: upper_arm_link, point: [0.0, 0.0, 0.425]}, radius: 0.088, links: [upper_arm_link]}
  - {name: ssl3, start: forearm_link, end: {frame: forearm_link, point: [0.0, 0.0, 0.39225]}, radius: 0.0801, links: [forearm_link]}
  - {name: ssl4, start: wrist_1_link, end: tool0, radius: 0.1426, links: [wrist_1_link, wrist_2_link, wrist_3_link]}

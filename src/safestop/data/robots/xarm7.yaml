# UFACTORY xArm 7: URDF and collision meshes from example-robot-data.
name: xarm7
summary: UFACTORY xArm 7, 7 joints (URDF and meshes from example-robot-data)
urdf: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
base: {position: [0.0, 0.0, 0.80], rpy: [0.0, 0.0, 0.0]}
tcp: link_eef
ready: [0.0, -0.5, 0.0, 0.8, 0.0, 1.3, 0.0]
limits:
  position_lower: [-3.141593, -2.059, -3.141593, -0.19198, -3.141593, -1.69297, -3.141593]
  position_upper: [3.141593, 2.0944, 3.141593, 3.927, 3.141593, 3.141593, 3.141593]
  acceleration: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
  sources:
    position_lower: URDF, with joints 1, 3, 5, 7 restricted from +-2 pi to +-pi (uniform random paths over two full turns nearly always break the speed limit)
    position_upper: URDF, joints 1, 3, 5, 7 restricted to +-pi
    velocity: URDF (3.14 rad/s; xArm 7 datasheet 180 deg/s)
    torque: URDF (50, 50, 30, 30, 30, 20, 20 N m)
    acceleration: not in the URDF; UFACTORY's SDK sets one joint-space maximum (set_joint_maxacc); 20 rad/s^2 is our reading of its ceiling, check your controller
    torque_rate: none published; the torque-rate-limited approach (3s) refuses this robot unless the file gives one
friction:
  model: none
  source: the URDF's <dynamics damping friction> are Gazebo simulation values, not identified friction; not used
# Radii: 'safestop robot fit-ssl xarm7' (the smallest capsules around the collision meshes).
ssls:
  - {name: ssl1, start: link_base, end: link2, radius: 0.0944, links: [link_base, link1]}
  - {name: ssl2, start: link2, end: link4, radius: 0.1359, links: [link2, link3]}
  - {name: ssl3, start: link4, end: link5, radius: 0.1293, links: [link4, link5]}
  - {name: ssl4, start: link6, end: link_eef, radius: 0.1043, links: [link6, link7]}

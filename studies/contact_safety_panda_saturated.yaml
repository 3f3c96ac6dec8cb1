# studies/contact_safety_panda.yaml with motors that saturate at their rated torque: the
# diagram's torque_limits clip the commanded torque at the URDF's effort (87 N*m on joints
# 1-4, 12 N*m on joints 5-7), and the momentum observer sees the torque they deliver. The
# same points, so that the two tables compare point for point; joint speeds are not limited
# (a real Panda stops when a joint goes past its velocity limit, this model does not).
title: "Power and force limiting on the Panda with saturating motors: the highest safe contact
  speed per reaction and body region"
diagram: ../diagrams/panda/human_contact.yaml
set:
  human.position: [0.557, 0, 0.59]                               # m
  trajectory.waypoints: [[0.30702, 0, 0.59027], [0.72, 0, 0.59027]]  # m
  torque_limits.upper: [87, 87, 87, 87, 12, 12, 12]              # N*m, the URDF's effort
  torque_limits.lower: [-87, -87, -87, -87, -12, -12, -12]
t_end: 1.9
grid:
  trajectory.speed: [0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
  reaction.strategy: [none, stop, gravity, reflex, retract]
  human.region: [hand, forearm, chest]
metrics: [contact]

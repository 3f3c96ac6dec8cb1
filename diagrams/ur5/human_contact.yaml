# A hand (or another body region) in the way of the UR5 (ISO/TS 15066 power and force
# limiting, in 3-D): the Panda's human_contact.yaml on the 6-joint arm. The TCP moves at a
# set speed along a straight line into a body region; the momentum observer's residual
# trips the monitor and the reaction takes over the motors.
#
#   trajectory (linear, trajectory.speed) -> impedance + gravity -> reaction
#   reaction -> torque_limits -> robot <- human (tau_ext = J_c^T F)
#   torque_limits, robot -> observer -> monitor -> reaction
#   reaction.time_scale -> trajectory
#
# Path: from the TCP's start fk(q0) = [-0.487, -0.109, 0.432] m along +x (towards the
# base) to x = -0.3 m at `trajectory.speed`; the body surface is the plane x = -0.35 m
# (normal [-1, 0, 0], the body at x > -0.35). The contact point is the TCP (the origin of
# wrist_3_link). The impedance holds the position only: with 6 joints and no rotational
# spring there is no self-motion to damp, and the light wrist keeps the rk4 step at 1 ms.
# Variants (reaction.strategy): none, stop, gravity, reflex, retract; free: the body recoils.
# Motors: ideal as shipped (torque_limits at +-.inf); saturating at the URDF's effort:
# --set "torque_limits.upper=[150, 150, 150, 28, 28, 28]" and the same negated for lower.
description: A body region in the path of the UR5, with collision detection and reaction
  (power and force limiting, ISO/TS 15066, in 3-D)

blocks:
  trajectory:
    type: Trajectory
    waypoints: [[-0.4869, -0.10915, 0.43186], [-0.3, -0.10915, 0.43186]]   # m; fk(q0)
    speed: 0.25                                            # m/s along the line
    interpolation: linear
  impedance: {type: CartesianImpedance, model: ur5, K: 4000, D: 400}   # N/m, N s/m
  gravity: {type: GravityCompensation, model: ur5}
  motors: {type: Sum, signs: "++"}                         # tau_nominal
  reaction:
    type: CollisionReaction
    model: ur5
    strategy: none
    K_stop: [20, 20, 20, 2, 2, 0.5]                        # N*m*s/rad, per joint inertia
    k_reflex: 2
    D_reflex: [10, 10, 10, 1, 1, 0.25]                     # N*m*s/rad
    retract_scale: -0.5
  torque_limits: {type: Saturation, lower: -.inf, upper: .inf}   # N*m: the motors' reach
  robot:
    type: Arm
    model: ur5
    q0: [0, -1.5708, 1.5708, -1.5708, -1.5708, 0]          # rad
  human:
    type: HumanContact
    model: ur5
    region: hand
    mode: clamped
    position: [-0.35, 0, 0.43]                              # m, a point of the body surface
    normal: [-1, 0, 0]                                     # out of the body, towards the arm
    area: 1 cm^2                                           # contact area for the pressure
  observer: {type: MomentumObserver, model: ur5, K_I: 50, period: 1 ms}
  monitor: {type: CollisionMonitor, threshold: 1, latch: true, period: 1 ms}

connections:
  - trajectory.x_des -> impedance.x_des
  - robot.q -> impedance.q
  - robot.qdot -> impedance.qdot
  - robot.q -> gravity.q
  - impedance.tau -> motors.in1
  - gravity.tau -> motors.in2
  - motors.out -> reaction.tau_nominal
  - reaction.tau -> torque_limits.in
  - torque_limits.out -> robot.tau
  - robot.q -> human.q
  - robot.qdot -> human.qdot
  - human.tau_ext -> robot.tau_ext
  - robot.q -> observer.q
  - robot.qdot -> observer.qdot
  - torque_limits.out -> observer.tau
  - observer.r -> monitor.r
  - monitor.detected -> reaction.detected
  - robot.q -> reaction.q
  - robot.qdot -> reaction.qdot
  - observer.r -> reaction.r
  - reaction.time_scale -> trajectory.time_scale

log: [robot.q, robot.qdot, robot.x, trajectory.x_des, human.F, human.force, human.pressure,
      human.energy, human.penetration, observer.r, monitor.detected, monitor.t_detect]

plots:
  - {title: "Contact force on the body region", signals: [human.force], ylabel: "F (N)"}
  - {title: "TCP position and target (body surface at x = -0.35 m)",
     signals: [robot.x, trajectory.x_des], ylabel: "x, y, z (m)", hlines: [-0.35]}
  - {title: "Residual r and detection", signals: [observer.r, monitor.detected],
     ylabel: "r (N*m)"}

solver: {method: rk4, step: 1 ms, t_end: 1.2, log_step: 1 ms}

variants:
  none: {reaction.strategy: none}
  stop: {reaction.strategy: stop}
  gravity: {reaction.strategy: gravity}
  reflex: {reaction.strategy: reflex}
  retract: {reaction.strategy: retract}
  free: {human.mode: free, solver.step: 0.1 ms, solver.log_step: 0.1 ms}   # a short impact

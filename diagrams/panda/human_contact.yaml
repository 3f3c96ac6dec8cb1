# A hand (or another body region) in the way of the Panda (ISO/TS 15066 power and force
# limiting, in 3-D): the TCP moves at a set speed along a straight line into a body region;
# the momentum observer's residual trips the monitor and the reaction takes over the motors.
# The loop of collision_reaction.yaml with the table replaced by a HumanContact block, and
# without the nullspace damping: over a run of about a second the self-motion stays small,
# and each step costs 40 % less.
#
#   trajectory (linear, trajectory.speed) -> impedance + gravity -> reaction
#   reaction -> torque_limits -> robot <- human (tau_ext = J_c^T F)
#   torque_limits, robot -> observer -> monitor -> reaction;  reaction.time_scale -> trajectory
#
# Path: from the TCP's start fk(q0) = [0.307, 0, 0.590] m along +x to x = 0.5 m at
# `trajectory.speed` (the contact speed: set it, e.g. --set trajectory.speed=0.3); the
# impedance follows the line at that speed after about 0.3 s, before the body surface, the
# plane x = 0.45 m (normal [-1, 0, 0], the body at x > 0.45). The contact point is the
# flange's origin (`human.link`, `human.point`: any point of any link). `human.mode`:
# clamped (the region is backed by a rigid surface: quasi-static contact) or free (the
# region recoils: transient). Regions and limits: the shipped ISO/TS 15066 table
# (blocks/robot/body_regions.yaml), `--set human.region=chest`.
# Variants (reaction.strategy): none, stop, gravity, reflex, retract (see
# collision_reaction.yaml); free: the body recoils.
# Motors: as shipped they deliver whatever is commanded (torque_limits at +-.inf); motors
# that saturate at their rated torque (the URDF's effort) and an observer that sees the torque
# they deliver: --set "torque_limits.upper=[87, 87, 87, 87, 12, 12, 12]"
#                --set "torque_limits.lower=[-87, -87, -87, -87, -12, -12, -12]"
description: A body region in the path of the Panda, with collision detection and reaction
  (power and force limiting, ISO/TS 15066, in 3-D)

blocks:
  trajectory:
    type: Trajectory
    waypoints: [[0.30702, 0, 0.59027], [0.5, 0, 0.59027]]   # m; start = fk(q0)
    speed: 0.25                                            # m/s along the line
    interpolation: linear
  impedance:
    type: CartesianImpedance
    model: panda
    K: 4000                                                # N/m
    D: 400                                                 # N s/m
    K_rot: 60                                              # N*m/rad
    D_rot: 3                                               # N*m*s/rad
  gravity: {type: GravityCompensation, model: panda}
  motors: {type: Sum, signs: "++"}                         # tau_nominal
  reaction:
    type: CollisionReaction
    model: panda
    strategy: none
    K_stop: [20, 20, 20, 20, 2, 2, 0.5]                    # N*m*s/rad, per joint inertia
    k_reflex: 2
    D_reflex: [10, 10, 10, 10, 1, 1, 0.25]                 # N*m*s/rad
    retract_scale: -0.5
  torque_limits: {type: Saturation, lower: -.inf, upper: .inf}   # N*m: the motors' reach
  robot:
    type: Arm
    model: panda
    q0: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]            # rad, the ready pose
  human:
    type: HumanContact
    model: panda
    region: hand
    mode: clamped
    link: panda_link8                                      # the flange
    point: [0, 0, 0]                                       # m, in the link's frame
    position: [0.45, 0, 0.59]                               # m, a point of the body surface
    normal: [-1, 0, 0]                                     # out of the body, towards the arm
    area: 1 cm^2                                           # contact area for the pressure
  observer: {type: MomentumObserver, model: panda, K_I: 50, period: 1 ms}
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
  - {title: "TCP position and target (body surface at x = 0.45 m)",
     signals: [robot.x, trajectory.x_des], ylabel: "x, y, z (m)", hlines: [0.45]}
  - {title: "Residual r and detection", signals: [observer.r, monitor.detected],
     ylabel: "r (N*m)"}

solver: {method: rk4, step: 1 ms, t_end: 1.3, log_step: 1 ms}

variants:
  none: {reaction.strategy: none}
  stop: {reaction.strategy: stop}
  gravity: {reaction.strategy: gravity}
  reflex: {reaction.strategy: reflex}
  retract: {reaction.strategy: retract}
  free: {human.mode: free, solver.step: 0.1 ms, solver.log_step: 0.1 ms}   # a short impact

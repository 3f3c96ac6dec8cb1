# Cartesian impedance with nullspace damping and singularity avoidance (report 2.5, 3.5,
# figs. 14-15).
#
#   x_des --> [ impedance: J^T (K (x_des - x) - D xdot) ] ----------+
#             [ nullspace: (I - J^T J^+T)(D_n qdot + tau_n2) ] ---(+)--tau--> [ robot ]--+
#             [ gravity: g(q) ] -----------------------------------+   no friction       |
#                 ^   ^   ^                                                              |
#                 +---+---+------------------------------ q, qdot -----------------------+
#
# K 16, D 25 (eq. 33), nullspace damping D_n = -6 (tau_0 = -6 qdot), x_des = [0.3, 0] m,
# which is about one link length: the natural way to reach it folds links 1 and 2 onto
# each other, a singularity (m_kin = l1 l2 |sin q2| -> 0).
#   no_avoidance  reaches the target folded, m_kin ~ 0 (fig. 14)
#   avoidance     tau_n2 = -k_s m_kin (m_kin - alpha) cot q2 for m_kin <= alpha = 0.08,
#                 k_s = 10000: pushes m_kin back above alpha (q_i itself has m_kin 0.056)
#                 and still reaches the target; it ends at 0.091 (fig. 15)
description: Impedance control to [0.3, 0] m with nullspace damping, with and without
  singularity avoidance (figs. 14-15)

blocks:
  robot:
    type: PlanarArm
    model: robots/planar3.yaml
    q0: "[-60, -30, 20] deg"
    friction: 0                               # the report disables friction here
  gravity: {type: GravityCompensation, model: robots/planar3.yaml}
  impedance:
    type: CartesianImpedance
    model: robots/planar3.yaml
    K: [[16, 0, 0], [0, 16, 0], [0, 0, 0]]   # eq. 33
    D: [[25, 0, 0], [0, 25, 0], [0, 0, 0]]
    x_des: [0.3, 0]
  nullspace:
    type: Nullspace
    model: robots/planar3.yaml
    D: -6
    avoid_singularity: false
    alpha: 0.08
    k_s: 10000
  motors: {type: Sum, signs: "+++"}           # tau = tau_i + tau_n + g(q)

connections:
  - robot.q -> impedance.q
  - robot.qdot -> impedance.qdot
  - robot.q -> nullspace.q
  - robot.qdot -> nullspace.qdot
  - robot.q -> gravity.q
  - impedance.tau -> motors.in1
  - nullspace.tau -> motors.in2
  - gravity.tau -> motors.in3
  - motors.out -> robot.tau

log: [robot.q, robot.x, robot.m_kin, robot.w, nullspace.tau, motors.out]

plots:
  - {title: "TCP position (target [0.3, 0])", signals: [robot.x], ylabel: "x, y (m)",
     hlines: [0.3, 0]}
  - {title: "Distance to the singularity m_kin", signals: [robot.m_kin], ylabel: "m_kin (m^2)",
     hlines: [0.08]}
  - {title: "Joint angles", signals: [robot.q], scale: deg, ylabel: "q (deg)"}

solver: {method: cvodes, t_end: 10, log_step: 0.01}

variants:
  no_avoidance: {nullspace.avoid_singularity: false}
  avoidance: {nullspace.avoid_singularity: true}

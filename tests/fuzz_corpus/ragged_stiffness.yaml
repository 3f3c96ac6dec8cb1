# impedance.K ragged
# mutated from cartesian_impedance.yaml
# variant: None
description: Cartesian impedance control of the TCP to [0.5, 0.5] m (figs. 11-13)
blocks:
  robot:
    type: PlanarArm
    model: robots/planar3.yaml
    q0: '[-60, -30, 20] deg'
    friction: 1
  gravity:
    type: GravityCompensation
    model: robots/planar3.yaml
  impedance:
    type: CartesianImpedance
    model: robots/planar3.yaml
    K:
    - - 14
      - 0
    - - 0
    D:
    - - 13
      - 0
      - 0
    - - 0
      - 13
      - 0
    - - 0
      - 0
      - 0
    x_des:
    - 0.5
    - 0.5
  motors:
    type: Sum
    signs: ++
connections:
- robot.q -> impedance.q
- robot.qdot -> impedance.qdot
- robot.q -> gravity.q
- impedance.tau -> motors.in1
- gravity.tau -> motors.in2
- motors.out -> robot.tau
log:
- robot.q
- robot.x
- robot.xdot
- robot.w
- motors.out
plots:
- title: TCP position (target x_des)
  signals:
  - robot.x
  ylabel: x, y (m)
  hlines:
  - 0.5
- title: Joint angles
  signals:
  - robot.q
  scale: deg
  ylabel: q (deg)
- title: Joint torques
  signals:
  - motors.out
  ylabel: tau (N m)
solver:
  method: cvodes
  t_end: 10
  log_step: 0.01
variants:
  stiff:
    impedance.K: 15
    impedance.D: 2
  damped:
    impedance.K: 5
    impedance.D: 10
  tuned:
    impedance.K: 14
    impedance.D: 13
  unreachable:
    impedance.x_des:
    - 0
    - 1.5

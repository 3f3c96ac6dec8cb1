# robot.q0: null (a null passed every parameter conversion)
# mutated from joint_pd.yaml
# variant: None
description: Joint PD control from q_i to q_des = 0 with gravity compensation (figs.
  5-7)
blocks:
  robot:
    type: PlanarArm
    model: robots/planar3.yaml
    q0: null
    friction: 1
  gravity:
    type: GravityCompensation
    model: robots/planar3.yaml
  pd:
    type: JointPD
    model: robots/planar3.yaml
    Kp: 18
    Kd: 12
    q_des:
    - 0
    - 0
    - 0
  motors:
    type: Sum
    signs: ++
connections:
- robot.q -> pd.q
- robot.qdot -> pd.qdot
- robot.q -> gravity.q
- pd.tau -> motors.in1
- gravity.tau -> motors.in2
- motors.out -> robot.tau
log:
- robot.q
- robot.qdot
- motors.out
- pd.tau
plots:
- title: Joint angles
  signals:
  - robot.q
  scale: deg
  ylabel: q (deg)
  hlines:
  - 0
- title: Joint torques
  signals:
  - motors.out
  ylabel: tau (N m)
solver:
  method: cvodes
  t_end: 10
  log_step: 0.01
variants:
  underdamped:
    pd.Kp: 25
    pd.Kd: 5
  overdamped:
    pd.Kp: 5
    pd.Kd: 15
  tuned:
    pd.Kp: 18
    pd.Kd: 12
  no_gravity:
    pd.Kp: 18
    pd.Kd: 12
    disable:
    - gravity

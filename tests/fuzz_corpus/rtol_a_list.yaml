# solver.rtol: [0] (a one-element list) crashed the solver settings
# mutated from free_fall.yaml
# variant: None
description: Free fall of the 3R arm from q_i, with and without joint friction (fig.
  3)
blocks:
  motors:
    type: Constant
    value:
    - 0
    - 0
    - 0
  robot:
    type: PlanarArm
    model: robots/planar3.yaml
    q0: '[-60, -30, 20] deg'
    friction: 1
connections:
- motors.y -> robot.tau
log:
- robot.q
- robot.qdot
- robot.x
plots:
- title: 'Fig. 3: joint angles without controller'
  signals:
  - robot.q
  scale: deg
  ylabel: q (deg)
  hlines:
  - -1.5707963267948966
  - 0
solver:
  method: cvodes
  rtol:
  - 0
  atol: 1.0e-10
  t_end: 10
  log_step: 0.01
variants:
  frictionless:
    robot.friction: 0

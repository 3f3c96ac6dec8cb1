# noise.period: [] (an empty array as a sample period)
# mutated from collision.yaml
# variant: None
description: Momentum-observer collision detection under a 10 N push at the TCP from
  1 s (figs. 16-19)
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
      - 0
    - - 0
      - 14
      - 0
    - - 0
      - 0
      - 0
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
  contact:
    type: ContactForce
    model: robots/planar3.yaml
    profile: step
    F:
    - 0
    - -10
    t_on: 1
  noise:
    type: NoiseSource
    std:
    - 0.001
    - 0.001
    - 0.001
    - 0.01
    - 0.01
    - 0.01
    period: []
    seed: 1
  q_meas:
    type: Sum
    signs: ++
  qdot_meas:
    type: Sum
    signs: ++
  observer:
    type: MomentumObserver
    model: robots/planar3.yaml
    K_I: 10
    friction: 1
connections:
- robot.q -> impedance.q
- robot.qdot -> impedance.qdot
- robot.q -> gravity.q
- impedance.tau -> motors.in1
- gravity.tau -> motors.in2
- motors.out -> robot.tau
- robot.q -> contact.q
- robot.qdot -> contact.qdot
- contact.tau_ext -> robot.tau_ext
- robot.q -> q_meas.in1
- noise.y[0:3] -> q_meas.in2
- robot.qdot -> qdot_meas.in1
- noise.y[3:6] -> qdot_meas.in2
- q_meas.out -> observer.q
- qdot_meas.out -> observer.qdot
- motors.out -> observer.tau
log:
- robot.q
- robot.qdot
- robot.x
- motors.out
- contact.tau_ext
- contact.F
- observer.r
- observer.F_hat
plots:
- title: Estimated external torque r against the true tau_ext
  signals:
  - observer.r
  - contact.tau_ext
  ylabel: torque (N m)
- title: Estimated TCP force
  signals:
  - observer.F_hat
  - contact.F
  ylabel: F (N)
- title: TCP position
  signals:
  - robot.x
  ylabel: x, y (m)
  hlines:
  - 0.5
solver:
  t_end: 10
  log_step: 1 ms
variants:
  clean:
    disable:
    - noise
  noise_KI1:
    observer.K_I: 1
  noise_KI10:
    observer.K_I: 10
  noise_KI100:
    observer.K_I: 100
  unmodelled_friction:
    observer.friction: 0
    disable:
    - noise

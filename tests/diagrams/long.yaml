description: the mass-spring-damper over a long horizon with fixed steps (for interruption)
blocks:
  pos: {type: Integrator, x0: 1.0}
  vel: {type: Integrator, x0: 0.0}
  spring: {type: Gain, k: -4.0}
  damper: {type: Gain, k: -0.4}
  acc: {type: Sum, signs: "++"}
connections:
  - pos.out -> spring.in
  - vel.out -> damper.in
  - spring.out -> acc.in1
  - damper.out -> acc.in2
  - acc.out -> vel.in
  - vel.out -> pos.in
solver: {method: rk4, step: 1 ms, t_end: 5000, log_step: 1 ms}

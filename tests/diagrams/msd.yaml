description: mass-spring-damper m x'' + c x' + k x = 0 from integrators, gains and a sum
blocks:
  pos: {type: Integrator, x0: 1.0}
  vel: {type: Integrator, x0: 0.0}
  spring: {type: Gain, k: -4.0}      # -k/m
  damper: {type: Gain, k: -0.4}      # -c/m
  acc: {type: Sum, signs: "++"}
connections:
  - pos.out -> spring.in
  - vel.out -> damper.in
  - spring.out -> acc.in1
  - damper.out -> acc.in2
  - acc.out -> vel.in
  - vel.out -> pos.in
log: [pos.out, vel.out]
solver: {t_end: 10, log_step: 1 ms, rtol: 1e-10, atol: 1e-12}

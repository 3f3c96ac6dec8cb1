description: a falling mass whose acceleration switches to upward braking below a height
blocks:
  accel: {type: Constant, value: -9.81}
  vel: {type: Integrator, x0: 0.0}
  pos: {type: Integrator, x0: 2.0}
connections:
  - accel.y -> vel.in
  - vel.out -> pos.in
events:
  - {name: brake, signal: pos.out, falling: 1.5, action: {set: {accel.value: 4.0}}}
log: [pos.out, vel.out, accel.y]
solver: {t_end: 1.0, log_step: 1 ms, rtol: 1e-10, atol: 1e-12}

description: a mass falling from rest under gravity; the run stops when it reaches the floor
blocks:
  gravity: {type: Constant, value: -9.81}
  vel: {type: Integrator, x0: 0.0}
  pos: {type: Integrator, x0: 2.0}
connections:
  - gravity.y -> vel.in
  - vel.out -> pos.in
events:
  - {signal: pos.out, falling: 0.0, action: stop}
log: [pos.out, vel.out]
solver: {t_end: 3.0, log_step: 1 ms, rtol: 1e-10, atol: 1e-12}

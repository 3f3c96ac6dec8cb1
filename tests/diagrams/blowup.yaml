description: an integrator fed by +1e3 times its own output overflows to inf
blocks:
  x: {type: Integrator, x0: 1.0}
  g: {type: Gain, k: 1000.0}
  y: {type: Gain, k: 2.0}
connections:
  - x.out -> g.in
  - g.out -> x.in
  - x.out -> y.in
solver: {t_end: 2.0, log_step: 10 ms}

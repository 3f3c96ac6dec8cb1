description: a constant drives a lag subsystem; its output is scaled outside
blocks:
  src: {type: Constant, value: 3.0}
  sub: {type: Subsystem, diagram: lag_inner.yaml}
  scale: {type: Gain, k: 10.0}
connections:
  - src.y -> sub.u
  - sub.y -> scale.in
log: [sub.int.out, sub.y, scale.out, src.y]
solver: {t_end: 1.0, log_step: 10 ms, rtol: 1e-10, atol: 1e-12}
variants:
  fast:
    sub.gain.k: 5.0
    src.value: 2.0
  quiet:
    disable: [scale]
  no_source:
    disable: src

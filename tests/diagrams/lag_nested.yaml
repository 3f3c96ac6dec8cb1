description: a unit step through a pair of lags two subsystem levels deep
blocks:
  step: {type: Step, t_step: 0.0}
  pair: {type: Subsystem, diagram: lag_pair.yaml, first.gain.k: 1.0}
  out: {type: Gain, k: 1.0}
connections:
  - step.y -> pair.u
  - pair.y -> out.in
log: [pair.first.int.out, pair.second.int.out, pair.mid, out.out]
solver: {t_end: 2.0, log_step: 10 ms, rtol: 1e-10, atol: 1e-12}

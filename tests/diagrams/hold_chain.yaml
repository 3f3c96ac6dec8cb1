description: >
  two sample-and-holds in series at 1 kHz and a 100 Hz one after them: all discrete blocks
  due at an instant update at once from the values just before it
blocks:
  ramp: {type: Ramp, slope: 1.0}
  first: {type: ZeroOrderHold, period: 1 ms, initial: -1.0}
  second: {type: ZeroOrderHold, period: 1 ms, initial: -2.0}
  slow: {type: ZeroOrderHold, period: 10 ms, initial: -3.0}
  area: {type: Integrator}
connections:
  - ramp.y -> first.in
  - first.out -> second.in
  - second.out -> slow.in
  - slow.out -> area.in
log: [first.out, second.out, slow.out, area.out]
solver: {t_end: 0.1, log_step: 0.5 ms}

description: a ramp sampled and held at 1 kHz (no continuous state)
blocks:
  ramp: {type: Ramp, slope: 3.0, initial: 0.5}
  hold: {type: ZeroOrderHold, period: 1 kHz}
connections:
  - ramp.y -> hold.in
log: [ramp.y, hold.out]
solver: {t_end: 0.5, log_step: 0.1 ms}

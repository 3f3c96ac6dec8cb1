description: seeded measurement noise at 100 Hz added to a constant
blocks:
  level: {type: Constant, value: [1.0, -2.0]}
  noise: {type: NoiseSource, std: [0.1, 0.5], mean: 0.0, seed: 42, period: 10 ms}
  meas: {type: Sum, signs: "++"}
connections:
  - level.y -> meas.in1
  - noise.y -> meas.in2
log: [noise.y, meas.out]
solver: {t_end: 0.2, log_step: 5 ms}

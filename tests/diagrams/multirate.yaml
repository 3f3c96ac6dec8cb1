description: >
  a 1 kHz and a 100 Hz sample-and-hold of one sine, a 1 kHz unit delay, a rate limiter, and an
  integrator of the 1 kHz held signal (a sampled-data loop without feedback)
blocks:
  src: {type: Sine, amplitude: 2.0, frequency: 3 Hz, phase: 0.1}
  zoh_fast: {type: ZeroOrderHold, period: 1 kHz}
  zoh_slow: {type: ZeroOrderHold, period: 10 ms}
  delay: {type: UnitDelay, period: 1 ms, initial: -5.0}
  limit: {type: RateLimiter, period: 1 ms, rate: 4.0}
  area: {type: Integrator, x0: 0.0}
connections:
  - src.y -> zoh_fast.in
  - src.y -> zoh_slow.in
  - src.y -> delay.in
  - src.y -> limit.in
  - zoh_fast.out -> area.in
log: [src.y, zoh_fast.out, zoh_slow.out, delay.out, limit.out, area.out]
solver: {t_end: 1.0, log_step: 0.25 ms}

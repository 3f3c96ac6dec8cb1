description: >
  a plant x' = -K u with u held by a 1 kHz sample-and-hold of x (a sampled proportional
  loop: x(t_k) = (1 - K h)^k), watched by a 100 Hz sample-and-hold and a 1 kHz unit delay
blocks:
  plant: {type: Integrator, x0: 1.0}
  sampler: {type: ZeroOrderHold, period: 1 ms}
  gain: {type: Gain, k: -50.0}
  watch: {type: ZeroOrderHold, period: 100 Hz, initial: 7.0}
  delay: {type: UnitDelay, period: 1 ms, initial: 3.0}
connections:
  - plant.out -> sampler.in
  - sampler.out -> gain.in
  - gain.out -> plant.in
  - plant.out -> watch.in
  - plant.out -> delay.in
log: [plant.out, sampler.out, watch.out, delay.out]
solver: {t_end: 0.2, log_step: 0.5 ms, rtol: 1e-10, atol: 1e-12}

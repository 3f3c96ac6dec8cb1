description: first-order lag T y' + y = u driven by a step, as a transfer function and from primitives
blocks:
  u: {type: Step, t_step: 0.3217, before: 0.0, after: 1.0}
  tf: {type: TransferFunction, num: [1.0], den: [0.25, 1.0]}
  y: {type: Integrator, x0: 0.0}
  err: {type: Sum, signs: "+-"}
  inv_t: {type: Gain, k: 4.0}          # 1/T
connections:
  - u.y -> tf.in
  - u.y -> err.in1
  - y.out -> err.in2
  - err.out -> inv_t.in
  - inv_t.out -> y.in
log: [u.y, tf.out, y.out]
solver: {t_end: 2, log_step: 1 ms, rtol: 1e-10, atol: 1e-12}

description: first-order lag y' = (u - y) / T used as a subsystem
blocks:
  err: {type: Sum, signs: "+-"}
  gain: {type: Gain, k: 2.0}       # 1/T
  int: {type: Integrator, x0: 0.0}
connections:
  - int.out -> err.in2
  - err.out -> gain.in
  - gain.out -> int.in
ports:
  inputs: {u: err.in1}
  outputs: {y: int.out}

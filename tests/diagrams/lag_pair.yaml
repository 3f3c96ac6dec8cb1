description: two first-order lags in series, each a lag_inner subsystem
blocks:
  first: {type: Subsystem, diagram: lag_inner.yaml}
  second: {type: Subsystem, diagram: lag_inner.yaml, gain.k: 3.0}
connections:
  - first.y -> second.u
ports:
  inputs: {u: first.u}
  outputs: {y: second.y, mid: first.y}

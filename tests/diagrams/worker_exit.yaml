# A worker that dies on a point: f passes level on, and its process exits when level > 0.5
# (tests/worker_exit.py). The studies' executors must lose only that point.
blocks:
  level: {type: Constant, value: 0.0}
  f:
    type: PythonFunction
    function: worker_exit:exit_above_half
    inputs: {u: 1}
    outputs: {y: 1}
connections: [level.y -> f.u]
solver: {t_end: 0.1, log_step: 10 ms}

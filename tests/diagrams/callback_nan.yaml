description: a Python callback that returns NaN from t = 0.5 s on, integrated downstream
blocks:
  src: {type: Constant, value: 1.0}
  cb:
    type: PythonFunction
    function: test_engine_plugin:nan_after_half
    inputs: {u: 1}
    outputs: {y: 1}
  gain: {type: Gain, k: 3.0}
  int: {type: Integrator, x0: 0.0}
connections:
  - src.y -> cb.u
  - cb.y -> gain.in
  - gain.out -> int.in
solver: {t_end: 1.0, log_step: 10 ms}

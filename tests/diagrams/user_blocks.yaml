description: user block classes from a Python module, and a Python callback
imports: [test_engine_plugin]
blocks:
  ramp: {type: Ramp, slope: 2.0, t_start: 0.0}
  affine: {type: TestAffine, a: 3.0, b: -1.0}
  cube: {type: test_engine_plugin.CubeBlock}
  cb:
    type: PythonFunction
    function: test_engine_plugin:square_and_time
    inputs: {u: 1}
    outputs: {y: 1, w: 2}
  area: {type: Integrator, x0: 0.0}
connections:
  - ramp.y -> affine.in
  - affine.out -> cube.in
  - ramp.y -> cb.u
  - cb.y -> area.in
log: [ramp.y, affine.out, cube.out, cb.y, cb.w, area.out]
solver: {t_end: 1.0, log_step: 10 ms, rtol: 1e-10, atol: 1e-12}

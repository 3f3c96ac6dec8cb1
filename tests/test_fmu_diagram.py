"""A whole closed-loop diagram exported as an FMU: variables, accuracy, inputs, refusals."""

from __future__ import annotations

import shutil
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import yaml
from conftest import DIAGRAMS, hrisim_cli
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from hrisim.fmus.diagram import diagram_fmu_spec
from hrisim.fmus.export import export_fmu

from hrisim.core.diagram import load
from hrisim.core.settings import SolverSettings

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc is needed to compile FMU binaries")

JOINT_PD = DIAGRAMS.parent.parent / "diagrams" / "joint_pd.yaml"
MODEL = str(JOINT_PD.parent / "robots" / "planar3.yaml")
Q = [f"robot.q[{i}]" for i in (1, 2, 3)]
TAU_EXT = [f"robot.tau_ext[{i}]" for i in (1, 2, 3)]
T_END = 10.0


@pytest.fixture(scope="module")
def loop_fmu(tmp_path_factory):
    """joint_pd (tuned) with the additive input robot.tau_ext and the output robot.q."""
    path = tmp_path_factory.mktemp("loop") / "joint_pd.fmu"
    result = hrisim_cli("fmu", "export", JOINT_PD, "--variant", "tuned", "--input",
                        "robot.tau_ext", "--output-port", "robot.q", "-o", path)
    assert result.exit_code == 0, result.output
    assert "6 states, 3 inputs, 3 outputs, 63 parameters" in result.output
    return path


def write_yaml(folder, name, data) -> str:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def joint_pd_driven(folder, tau_ext) -> str:
    """joint_pd (tuned) with robot.tau_ext driven by a Constant."""
    data = yaml.safe_load(JOINT_PD.read_text())
    for block in data["blocks"].values():
        if "model" in block:
            block["model"] = MODEL
    data["blocks"]["ext"] = {"type": "Constant", "value": [float(v) for v in tau_ext]}
    data["connections"].append("ext.y -> robot.tau_ext")
    return write_yaml(folder, "joint_pd_driven.yaml", data)


def accurate(diagram, method="cvodes", **values):
    settings = SolverSettings(method=method, rtol=1e-10, atol=1e-12, t_end=T_END,
                              log_step=0.01)
    for key, value in values.items():
        setattr(settings, key, value)
    return diagram.simulate(settings=settings)


def columns(result, names):
    return np.column_stack([result[n] for n in names])


def test_loop_fmu_variables(loop_fmu):
    assert validate_fmu(str(loop_fmu)) == []
    md = read_model_description(loop_fmu)
    variables = {v.name: v for v in md.modelVariables}
    states = [u.variable.name for u in md.derivatives]
    assert states == [f"der({n})" for n in Q + [f"robot.qdot[{i}]" for i in (1, 2, 3)]]
    assert "clock" not in variables  # joint_pd does not depend on time
    assert [v.name for v in md.modelVariables if v.causality == "input"] == TAU_EXT
    assert [v.name for v in md.modelVariables if v.causality == "output"] == Q
    q0 = load(JOINT_PD, "tuned").blocks["robot"].d.x0[:3]
    assert [float(variables[n].start) for n in Q] == list(q0)
    assert float(variables["pd.Kp[2,2]"].start) == 18.0
    assert float(variables["pd.Kp[2,1]"].start) == 0.0
    assert float(variables["pd.Kd[3,3]"].start) == 12.0
    assert variables["pd.Kp[1,1]"].unit == "N.m/rad"  # FMI spelling
    assert variables["robot.friction[1]"].variability == "tunable"
    assert not any(n.endswith("__enabled__") for n in variables)


def test_model_exchange_matches_the_engine(loop_fmu):
    reference = accurate(load(JOINT_PD, "tuned"))
    fmu = simulate_fmu(loop_fmu, fmi_type="ModelExchange", solver="CVode",
                       relative_tolerance=1e-10, stop_time=T_END, output_interval=0.01,
                       output=Q)
    assert np.allclose(fmu["time"], reference.time, rtol=0, atol=1e-12)
    error = np.abs(columns(fmu, Q) - reference["robot.q"]).max()
    assert error < 1e-6, error
    assert np.abs(reference["robot.q"][-1]).max() < 1e-3  # it did converge to q_des = 0


def test_co_simulation_matches_the_engine_rk4(loop_fmu):
    reference = load(JOINT_PD, "tuned").simulate(settings=SolverSettings(
        method="rk4", step=1e-3, t_end=T_END, log_step=1e-3))
    # the stop time (10 s) from the default experiment
    fmu = simulate_fmu(loop_fmu, fmi_type="CoSimulation", output_interval=1e-3, output=Q,
                       start_values={"cs_step": 1e-3})
    assert np.allclose(fmu["time"], reference.time, rtol=0, atol=1e-12)
    error = np.abs(columns(fmu, Q) - reference["robot.q"]).max()
    assert error < 1e-6, error


def test_constant_input_shifts_the_equilibrium(loop_fmu, tmp_path):
    tau_ext = np.array([1.5, -0.9, 0.4])
    reference = accurate(load(joint_pd_driven(tmp_path, tau_ext)))
    fmu = simulate_fmu(loop_fmu, fmi_type="ModelExchange", solver="CVode",
                       relative_tolerance=1e-10, stop_time=T_END, output_interval=0.01,
                       output=Q, start_values=dict(zip(TAU_EXT, tau_ext)))
    q = columns(fmu, Q)
    assert np.abs(q - reference["robot.q"]).max() < 1e-6
    # gravity is compensated exactly: at rest Kp (q_des - q) + tau_ext = 0
    assert np.allclose(q[-1], tau_ext / 18.0, rtol=0, atol=1e-4)


def test_exported_ports_and_a_time_source(tmp_path):
    """Exported ports through a subsystem; a Sine source reads the FMU's time (no state)."""
    path = write_yaml(tmp_path, "lagged_sine.yaml", {
        "blocks": {
            "src": {"type": "Sine", "amplitude": 2.0, "frequency": 0.5},
            "zero": {"type": "Constant", "value": 0.0},
            "add": {"type": "Sum", "signs": "++"},
            "lag": {"type": "Subsystem", "diagram": str(DIAGRAMS / "lag_inner.yaml")},
        },
        "connections": ["src.y -> add.in1", "zero.y -> add.in2", "add.out -> lag.u"],
        "ports": {"inputs": {"d": "add.in2"}, "outputs": {"y": "lag.y", "s": "src.y"}},
    })
    spec = diagram_fmu_spec(load(path))
    assert spec.state_names == ["lag.int.x[1]"]
    assert spec.input_names == ["d"] and spec.output_names == ["y", "s"]
    assert {"src.amplitude", "src.frequency", "lag.gain.k", "zero.value"} <= \
        set(spec.parameter_names)
    assert spec.units["src.frequency"] == "Hz"
    fmu = export_fmu(spec, tmp_path / "lagged_sine.fmu")
    assert validate_fmu(str(fmu)) == []
    result = simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=3.0, output_interval=1e-3,
                          output=["y", "s"],
                          start_values={"d": 0.3, "src.frequency": 0.8})
    reference = load(path, set={"zero.value": 0.3, "src.frequency": 0.8}).simulate(
        settings=SolverSettings(method="rk4", step=1e-3, t_end=3.0, log_step=1e-3))
    assert np.abs(result["time"] - reference.time).max() < 1e-12
    assert np.abs(result["s"] - reference["src.y"][:, 0]).max() < 1e-9
    assert np.abs(result["y"] - reference["lag.int.out"][:, 0]).max() < 1e-9


def test_command_line_errors(tmp_path):
    out = tmp_path / "x.fmu"
    cases = [
        (["--input", "robot.tau_extt"], "did you mean 'robot.tau_ext'?"),
        (["--input", "robot.q"], "'robot.q' is not an input port"),
        (["--output-port", "robot.qq"], "no signal 'robot.qq'"),
        (["--friction", "0.5"], "--friction applies to robot plants"),
        (["--variant", "nope"], "nope"),
    ]
    for args, message in cases:
        result = hrisim_cli("fmu", "export", JOINT_PD, *args, "-o", out)
        assert result.exit_code == 2, (args, result.output)
        assert message in result.output, (args, result.output)
    result = hrisim_cli("fmu", "export", "planar3", "--set", "pd.Kp=3", "-o", out)
    assert result.exit_code == 2 and "--set applies to diagram files" in result.output
    assert not out.exists()


def test_help_names_both_sources():
    text = " ".join(hrisim_cli("fmu", "export", "--help").output.split())
    assert "diagram file SOURCE" in text and "--output-port" in text


def test_default_experiment_is_the_solver_section(loop_fmu, tmp_path):
    experiment = read_model_description(loop_fmu).defaultExperiment
    values = [float(getattr(experiment, k)) for k in ("startTime", "stopTime", "tolerance",
                                                      "stepSize")]
    assert values == [0.0, 10.0, 1e-8, 1e-3]  # joint_pd: t_end 10, rtol and step defaults
    spec = diagram_fmu_spec(load(JOINT_PD), stop_time=2.5)
    assert (spec.experiment.stop_time, spec.cs_step) == (2.5, 1e-3)
    data = yaml.safe_load(JOINT_PD.read_text())
    data["solver"] = {"method": "rk4", "step": "0.5 ms", "t_end": 3, "rtol": 1e-6}
    for block in data["blocks"].values():
        if "model" in block:
            block["model"] = MODEL
    spec = diagram_fmu_spec(load(write_yaml(tmp_path, "fast.yaml", data)))
    e = spec.experiment
    assert (e.start_time, e.stop_time, e.tolerance, e.step_size, spec.cs_step) == \
        (0.0, 3.0, 1e-6, 5e-4, 5e-4)


def test_every_variable_has_its_unit_and_a_description():
    spec = diagram_fmu_spec(load(JOINT_PD, "tuned"))  # outputs: the logged signals
    units, texts = spec.units, spec.descriptions
    for i in (1, 2, 3):
        assert units[f"robot.q[{i}]"] == "rad" and units[f"robot.qdot[{i}]"] == "rad/s"
        assert units[f"der(robot.qdot[{i}])"] == "rad/s2"
        assert units[f"motors.out[{i}]"] == "N.m"  # a Sum: the unit of robot.tau it drives
        assert units[f"robot.friction[{i}]"] == "N.m.s/rad"
    theta = [units[f"robot.theta[{i}]"] for i in range(1, 14)]
    assert theta == ["m"] * 3 + ["kg"] * 3 + ["m"] * 3 + ["kg.m2"] * 3 + ["m/s2"]
    assert texts["robot.theta[4]"] == "robot parameter m1: mass of link 1"
    assert texts["pd.Kp[2,2]"].startswith("stiffness") and "JointPD pd" in texts["pd.Kp[2,2]"]
    assert texts["motors.out[1]"] == "output out of Sum motors"
    assert texts["robot.qdot[2]"] == "joint rates (output qdot of PlanarArm robot)"
    assert texts["robot.q[1]"] == "joint angles (output q of PlanarArm robot)"
    named = spec.state_names + spec.input_names + spec.output_names + spec.parameter_names
    assert all(texts.get(n) for n in named)
    free_fall = diagram_fmu_spec(load(JOINT_PD.with_name("free_fall.yaml")))
    assert free_fall.units["motors.value[1]"] == "N.m"  # a Constant: the unit of its output
    driven = diagram_fmu_spec(load(JOINT_PD, "tuned"), inputs=["robot.tau_ext"])
    assert driven.descriptions["robot.tau_ext[1]"] == (
        "external joint torque (input tau_ext of PlanarArm robot), added to what drives "
        "robot.tau_ext")


def shipped_diagram_fmu(path, folder):
    """The FMU of a shipped diagram, or None when the diagram cannot be exported."""
    try:
        spec = diagram_fmu_spec(load(path))
    except ValueError as exc:
        assert "cannot export the diagram as an FMU" in str(exc), exc
        return None
    return export_fmu(spec, folder / f"{path.stem}.fmu")


def test_every_shipped_diagram_that_can_export_validates(tmp_path):
    shipped = sorted(JOINT_PD.parent.glob("*.yaml"))
    with ThreadPoolExecutor(2) as pool:  # the compiler runs outside the GIL
        fmus = dict(zip((p.stem for p in shipped),
                        pool.map(lambda p: shipped_diagram_fmu(p, tmp_path), shipped)))
    exported = sorted(name for name, fmu in fmus.items() if fmu)
    continuous = {"joint_pd", "joint_pd_zeta", "gravity_compensation", "free_fall",
                  "cartesian_impedance", "nullspace"}
    assert continuous | {"collision", "collision_reaction", "joint_pd_sampled"} <= \
        set(exported)
    for name in exported:
        assert validate_fmu(str(fmus[name])) == [], name
        md = read_model_description(fmus[name])
        assert all(v.description for v in md.modelVariables), name
        if name in continuous:  # every one has a unit here
            assert all(v.unit for v in md.modelVariables), name
        assert all(u.baseUnit is not None for u in md.unitDefinitions), name
        assert float(md.defaultExperiment.stopTime) > 0, name


def test_a_file_name_that_is_no_identifier(tmp_path):
    path = tmp_path / "_x.yaml"
    path.write_text((DIAGRAMS / "lag.yaml").read_text())
    result = hrisim_cli("fmu", "export", path, "-o", tmp_path / "x.fmu")
    assert result.exit_code == 0, result.output
    md = read_model_description(tmp_path / "x.fmu")
    assert md.modelName == "_x" and md.coSimulation.modelIdentifier == "x"
    assert validate_fmu(str(tmp_path / "x.fmu")) == []


def test_plant_stop_time_option(tmp_path):
    result = hrisim_cli("fmu", "export", "planar3", "--t-end", "2.5 s", "-o", tmp_path / "p.fmu")
    assert result.exit_code == 0, result.output
    experiment = read_model_description(tmp_path / "p.fmu").defaultExperiment
    assert (experiment.startTime, experiment.stopTime, experiment.stepSize) == \
        ("0.0", "2.5", "0.001")
    result = hrisim_cli("fmu", "export", "planar3", "--t-end", "0", "-o", tmp_path / "q.fmu")
    assert result.exit_code == 2 and "--t-end 0: give one positive time" in result.output


def test_a_diagram_of_one_signal_exports(tmp_path):
    """A lone Sine: one signal and no state; the FMU gives sin(2 pi f t) in ME and CS."""
    path = write_yaml(tmp_path, "sine.yaml", {
        "blocks": {"src": {"type": "Sine", "amplitude": 2.0, "frequency": 0.5}},
        "ports": {"outputs": {"s": "src.y"}},
    })
    spec = diagram_fmu_spec(load(path))
    assert spec.output_names == ["s"] and spec.state_names == []
    fmu = export_fmu(spec, tmp_path / "sine.fmu")
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(fmu).numberOfContinuousStates == 0
    for fmi_type in ("CoSimulation", "ModelExchange"):
        result = simulate_fmu(fmu, fmi_type=fmi_type, stop_time=1.0, output_interval=1e-3,
                              output=["s"])
        assert np.abs(result["s"] - 2.0 * np.sin(np.pi * result["time"])).max() < 1e-12


def test_an_open_saturation_limit_exports_as_the_largest_double_and_clips_nothing(tmp_path):
    """lower: -.inf (no lower limit) becomes the start value -1.797e308, a finite number
    FMI and C accept; the FMU's output is min(t, 0.5) on a unit ramp, as hrisim's run."""
    path = tmp_path / "clip.yaml"
    path.write_text(yaml.safe_dump({
        "blocks": {"one": {"type": "Step", "t_step": 0}, "ramp": {"type": "Integrator"},
                   "clip": {"type": "Saturation", "lower": float("-inf"), "upper": 0.5}},
        "connections": ["one.y -> ramp.in", "ramp.out -> clip.in"],
        "log": ["clip.out"], "solver": {"t_end": 1, "step": "10 ms", "log_step": "10 ms"}}))
    fmu = tmp_path / "clip.fmu"
    result = hrisim_cli("fmu", "export", path, "--output-port", "clip.out", "-o", fmu)
    assert result.exit_code == 0, result.output
    assert validate_fmu(str(fmu)) == []
    start = {v.name: v.start for v in read_model_description(fmu).modelVariables}
    assert float(start["clip.lower"]) == -np.finfo(float).max
    out = simulate_fmu(fmu, fmi_type="CoSimulation", output_interval=0.01)
    np.testing.assert_allclose(out["clip.out"], np.minimum(out["time"], 0.5), atol=1e-12)

"""FMU export of sampled and noisy diagrams: instants inside the FMU, noise tables, horizon.

collision.yaml has a seeded NoiseSource (a table source); collision_reaction.yaml a sampled,
latching CollisionMonitor.  Their FMUs (FMI 3.0 and 2.0) are run by fmpy against hrisim's
fixed-step runs of the same diagrams at the same step; a small noisy diagram checks the
table's resource file, the horizon and the tick grid.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import hrisim_cli
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu
from hrisim.fmus.diagram import diagram_fmu_spec
from hrisim.fmus.sampled import NoiseTable
from test_fmu_export import Log

from hrisim.core.diagram import load
from hrisim.core.settings import SolverSettings

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc is needed to compile FMU binaries")

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
COLLISION, REACTION = DIAGRAMS / "collision.yaml", DIAGRAMS / "collision_reaction.yaml"
H = 1e-3
T_NOISE, T_REACTION = 1.2, 2.0
NOISE_OUT = ["robot.q", "observer.r", "noise.y"]
REACTION_OUT = ["robot.q", "observer.r", "monitor.detected", "reaction.tau"]


def export(folder, source, version, t_end, outputs, *options):
    path = folder / f"{source.stem}_fmi{version}.fmu"
    args = [a for o in outputs for a in ("--output-port", o)]
    result = hrisim_cli("fmu", "export", source, "--fmi", version, "--t-end", t_end, *args,
                        *options, "-o", path)
    assert result.exit_code == 0, result.output
    return path, result.output


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    """collision.yaml (noise seed 1) as an FMI 3.0 FMU for 0 .. 1.2 s."""
    path, text = export(tmp_path_factory.mktemp("noisy"), COLLISION, "3", T_NOISE, NOISE_OUT)
    assert "noise tables for 0 .. 1.2 s (seed fixed at export) and 0.024 s past it" in text
    return path


@pytest.fixture(scope="module")
def reaction(tmp_path_factory):
    """collision_reaction.yaml (stop) as an FMI 2.0 FMU for 0 .. 2 s."""
    path, text = export(tmp_path_factory.mktemp("reaction"), REACTION, "2", T_REACTION,
                        REACTION_OUT, "--variant", "stop")
    assert "2 discrete states" in text
    return path


@pytest.fixture(scope="module")
def drift(tmp_path_factory):
    """A random walk x' = n, n seeded noise at 1 ms, as an FMI 2.0 FMU for 0 .. 0.5 s."""
    folder = tmp_path_factory.mktemp("drift")
    path = folder / "drift.yaml"
    path.write_text(yaml.safe_dump({
        "blocks": {"noise": {"type": "NoiseSource", "std": [0.5, 2.0], "period": "1 ms",
                             "seed": 7},
                   "walk": {"type": "Integrator", "x0": [0.0, 1.0]}},
        "connections": ["noise.y -> walk.in"],
        "log": ["walk.out", "noise.y"],
        "solver": {"t_end": 0.5},
    }))
    return path, export(folder, path, "2", 0.5, [])[0]


def hrisim_run(source, method, t_end, variant=None):
    return load(source, variant).simulate(log="all", settings=SolverSettings(
        method=method, step=H, t_end=t_end, log_step=H))


def worst(fmu, reference, names) -> float:
    assert np.abs(fmu["time"] - reference.time).max() < 1e-12
    return max(np.abs(columns(fmu, n, reference[n].shape[1]) - reference[n]).max()
               for n in names)


def columns(result, name, n):
    """An output of an FMI 2.0 result, q[1]..q[n] stacked (FMI 3.0 results have arrays)."""
    if name in result.dtype.names:
        return result[name].reshape(len(result), -1)
    return np.column_stack([result[f"{name}[{i}]"] for i in range(1, n + 1)])


def test_noisy_co_simulation_matches_hrisim_rk4(noisy):
    assert validate_fmu(str(noisy)) == []
    reference = hrisim_run(COLLISION, "rk4", T_NOISE)
    fmu = simulate_fmu(noisy, fmi_type="CoSimulation", output_interval=H)
    assert np.abs(fmu["time"] - reference.time).max() < 1e-12
    for name in NOISE_OUT:
        n = reference[name].shape[1]
        error = np.abs(columns(fmu, name, n) - reference[name]).max()
        assert error <= 1e-9, (name, error)
    # the noise is hrisim's sequence, sample for sample
    assert np.array_equal(columns(fmu, "noise.y", 6), reference["noise.y"])
    assert np.std(reference["noise.y"][:, 0]) > 5e-4


def test_noise_table_is_numpy_default_rng_of_the_seed(drift, tmp_path):
    source, fmu = drift
    spec = diagram_fmu_spec(load(source))
    (table,) = spec.sampled.tables
    std = np.array([0.5, 2.0])
    # ticks 0 .. 500 and a margin of 500 / 50 ticks past the horizon
    expected = std * np.random.default_rng(7).standard_normal((511, 2))
    assert table.rows.shape == (511, 2) and np.array_equal(table.rows, expected)
    rows = np.loadtxt(Path(extract(fmu, tmp_path)) / "resources" / "noise.csv", delimiter=",")
    assert np.array_equal(rows, expected)  # written at full precision
    reseeded = diagram_fmu_spec(load(source, set={"noise.seed": 8}), stop_time=0.01)
    assert np.array_equal(reseeded.sampled.tables[0].rows,
                          std * np.random.default_rng(8).standard_normal((12, 2)))
    assert not any("seed" in n for n in spec.parameter_names)  # fixed at export
    # the FMU integrates exactly hrisim's noise: x(t_k) = x0 + h (n_0 + ... + n_k-1)
    result = simulate_fmu(fmu, fmi_type="CoSimulation", output_interval=H,
                          output=["walk.out[1]", "walk.out[2]", "noise.y[1]"])
    walk = np.column_stack([result["walk.out[1]"], result["walk.out[2]"]])
    closed = np.vstack([[0.0, 1.0], [0.0, 1.0] + H * np.cumsum(expected[:500], axis=0)])
    assert np.abs(walk - closed).max() < 1e-13
    assert np.array_equal(result["noise.y[1]"], expected[:501, 0])


def cs_instance(path, tmp_path, log):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, tmp_path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="inst")
    fmu.instantiate(callbacks=log.callbacks)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def test_past_the_horizon_and_off_the_grid_are_errors(drift, tmp_path):
    log = Log()
    fmu = cs_instance(drift[1], tmp_path, log)
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 0.0005)  # inside a tick
    assert "not on the tick grid of 0.001 s" in log.messages[-1][2]
    fmu.doStep(0.0, 0.5)  # up to the horizon: fine
    fmu.doStep(0.5, 0.01)  # and the margin of 1/50 of it past the horizon
    with pytest.raises(FMICallException):
        fmu.doStep(0.51, H)
    status, category, message = log.messages[-1]
    assert (status, category) == (3, "logStatusError")  # fmi2Error
    assert "past the 0.51 s for which the noise tables were drawn" in message
    assert "--t-end" in message
    fmu.freeInstance()


def test_a_last_step_onto_the_point_already_reached_moves_only_the_time(drift, tmp_path):
    """An importer that sums its steps (t += h, as OMSimulator does) ends a hair short of a
    tick, then steps the rest: that step is accepted and changes nothing."""
    log = Log()
    summed = cs_instance(drift[1], tmp_path / "summed", log)
    t = 0.0
    for _ in range(499):
        summed.doStep(t, H)
        t += H
    short = 0.5 - 1e-13 - t
    summed.doStep(t, short)  # within the grid's rounding of tick 500
    summed.doStep(t + short, 1e-13)  # onto 0.5 itself
    exact = cs_instance(drift[1], tmp_path / "exact", Log())
    exact.doStep(0.0, 0.5)
    refs = [v.valueReference for v in read_model_description(drift[1]).modelVariables
            if v.name.startswith("walk.out")]
    assert summed.getReal(refs) == exact.getReal(refs)
    assert not [m for m in log.messages if m[0] > 1], log.messages
    for fmu in (summed, exact):
        fmu.freeInstance()


def test_hrisim_runs_a_noise_fmu_over_its_whole_experiment(drift, tmp_path):
    """The master's last step ends on t_end (none from t_end past it), and the FMU is told
    the stop time: the run equals fmpy's over the FMU's default experiment."""
    path = tmp_path / "walk_fmu.yaml"
    path.write_text(yaml.safe_dump({
        "blocks": {"c": {"type": "Fmu", "path": str(drift[1]), "interface": "cs",
                         "step": "1 ms"}},
        "solver": {"t_end": 0.5, "log_step": H}}))
    trace = load(path, trust=True).simulate(log="all")
    reference = simulate_fmu(drift[1], fmi_type="CoSimulation", output_interval=H)
    assert trace.time[-1] == 0.5 and reference["time"][-1] == 0.5
    assert np.abs(trace["c.walk_out"] - columns(reference, "walk.out", 2)).max() < 1e-15
    # an end off the FMU's points: the step that would cross it is not taken, the outputs
    # of the last point hold (the FMU's tick grid would refuse a shorter step)
    short = load(path, trust=True).simulate(log="all", settings=SolverSettings(
        t_end=0.4995, log_step=H / 2))
    assert short.time[-1] == 0.4995
    assert np.array_equal(short["c.walk_out"][-1], columns(reference, "walk.out", 2)[499])


def test_hrisim_runs_an_fmi3_noise_fmu_over_its_whole_experiment(noisy, tmp_path):
    """FMI 3.0 (stopTimeDefined): collision.yaml's noise FMU for its 1.2 s, as fmpy runs it."""
    path = tmp_path / "noisy_fmu.yaml"
    path.write_text(yaml.safe_dump({
        "blocks": {"c": {"type": "Fmu", "path": str(noisy), "interface": "cs",
                         "step": "1 ms"}},
        "solver": {"t_end": T_NOISE, "log_step": H}}))
    trace = load(path, trust=True).simulate(log="all")
    reference = simulate_fmu(noisy, fmi_type="CoSimulation", output_interval=H)
    assert trace.time[-1] == T_NOISE and reference["time"][-1] == T_NOISE
    for name in NOISE_OUT:
        port = "c." + name.replace(".", "_")
        assert np.abs(trace[port] - columns(reference, name, trace[port].shape[1])).max() \
            < 1e-15, name


def test_the_stop_time_reaches_the_fmu(drift):
    from hrisim.fmus.fmi2_io import Fmi2Instance
    from hrisim.fmus.fmi_io import FmuCallError

    md = read_model_description(drift[1])
    outputs = [(v, 1) for v in md.modelVariables if v.causality == "output"]
    binary = Fmi2Instance(drift[1], md, "cs", "c", [], outputs, 0, 0,
                          {"path": "path", "start_values": "start_values"})
    binary.instantiate(0.0, [], t_end=0.3)
    binary.do_step(0.0, 0.3)
    with pytest.raises(FmuCallError, match="ends after the stop time 0.29999"):
        binary.do_step(0.3, H)
    binary.free()


def test_reaction_co_simulation_matches_hrisim_rk4(reaction):
    """The FMU steps its ticks internally: the monitor samples at every one."""
    assert validate_fmu(str(reaction)) == []
    md = read_model_description(reaction)
    variables = {v.name: v for v in md.modelVariables}
    assert variables["monitor.z[2]"].variability == "discrete"
    reference = hrisim_run(REACTION, "rk4", T_REACTION, "stop")
    fmu = simulate_fmu(reaction, fmi_type="CoSimulation", output_interval=H)
    error = worst(fmu, reference, REACTION_OUT)
    assert error <= 1e-9, error
    detected = fmu["monitor.detected"].reshape(-1)
    assert detected[0] == 0 and detected[-1] == 1  # it hit the wall and latched


def test_model_exchange_instants_are_time_events(reaction, noisy):
    reference = hrisim_run(REACTION, "euler", T_REACTION, "stop")
    fmu = simulate_fmu(reaction, fmi_type="ModelExchange", solver="Euler", step_size=H,
                       output_interval=H, record_events=False)
    error = worst(fmu, reference, REACTION_OUT)
    assert error <= 1e-9, error
    reference = hrisim_run(COLLISION, "euler", T_NOISE)
    fmu = simulate_fmu(noisy, fmi_type="ModelExchange", solver="Euler", step_size=H,
                       output_interval=H, record_events=False)
    for name in NOISE_OUT:
        n = reference[name].shape[1]
        assert np.abs(columns(fmu, name, n) - reference[name]).max() <= 1e-9, name


def test_next_event_time_and_the_horizon_in_model_exchange(drift, tmp_path):
    md = read_model_description(drift[1])
    log = Log()
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(drift[1], tmp_path),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="inst")
    fmu.instantiate(callbacks=log.callbacks)
    fmu.setupExperiment(startTime=5.0)  # the diagram's time 0 is the FMU's 5 s
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    info = fmu.newDiscreteStates()
    assert info[4] and info[5] == 5.0 + H  # nextEventTimeDefined, nextEventTime
    fmu.enterContinuousTimeMode()
    fmu.setTime(5.0 + 0.5)
    fmu.setTime(5.0 + 0.5 + H)  # where an integrator probes past the stop time
    fmu.setTime(5.0 + 0.51)  # the margin: 1/50 of the horizon
    with pytest.raises(FMICallException):
        fmu.setTime(5.0 + 0.51 + H)
    assert "past the 0.51 s" in log.messages[-1][2]
    fmu.freeInstance()


def test_a_stateless_sampled_diagram_has_no_continuous_state(tmp_path):
    path = tmp_path / "held_sine.yaml"
    path.write_text(yaml.safe_dump({
        "blocks": {"src": {"type": "Sine", "amplitude": 2.0, "frequency": 3.0},
                   "hold": {"type": "ZeroOrderHold", "period": "10 ms"}},
        "connections": ["src.y -> hold.in"],
        "ports": {"outputs": {"held": "hold.out"}},
        "solver": {"t_end": 1.0, "step": "1 ms"},
    }))
    spec = diagram_fmu_spec(load(path))
    assert spec.state_names == [] and spec.discrete_names == ["hold.z[1]"]
    assert spec.sampled.tables == () and spec.sampled.tick.denominator == 1000
    fmu, _ = export(tmp_path, path, "2", 1.0, [])
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(fmu).numberOfContinuousStates == 0
    result = simulate_fmu(fmu, fmi_type="CoSimulation", output_interval=H, output=["held"])
    sample_times = np.floor(np.round(result["time"] / 0.01, 9)) * 0.01
    assert np.abs(result["held"] - 2.0 * np.sin(6 * np.pi * sample_times)).max() < 1e-12
    reference = hrisim_run(path, "rk4", 1.0)
    assert np.abs(result["held"] - reference["hold.out"][:, 0]).max() == 0.0


def test_a_diagram_with_an_opaque_block_is_refused():
    source = Path(__file__).resolve().parent / "diagrams" / "callback_nan.yaml"
    with pytest.raises(ValueError, match="block 'cb' \\(PythonFunction\\) is evaluated outside "
                                         "CasADi"):
        diagram_fmu_spec(load(source, trust=True))


def test_a_damaged_noise_table_is_refused_at_instantiation(drift, tmp_path):
    unzipped = Path(extract(drift[1], tmp_path))
    table = unzipped / "resources" / "noise.csv"
    table.write_text("".join(table.read_text().splitlines(keepends=True)[:-1]))  # a row short
    md = read_model_description(drift[1])
    log = Log()
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="inst")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=log.callbacks)
    assert "noise.csv does not hold 1022 numbers (511 rows of 2)" in log.messages[-1][2]


def test_a_noise_table_with_a_long_description_holds_its_numbers_only():
    """A noise source's std of 14 values prints over two lines (the Panda's collision
    diagram): the table's text is still its comment lines and its rows, which the FMU
    counts when it is instantiated."""
    std = np.array([1e-4] * 7 + [5e-3] * 7)
    rows = np.arange(28.0).reshape(2, 14)
    table = NoiseTable("noise", 0, 1, 0, rows, f"NoiseSource noise: std {std}, drawn at export")
    assert "\n" in str(std)
    data = [line for line in table.csv().splitlines() if not line.startswith("#")]
    assert [[float(v) for v in line.split(",")] for line in data] == rows.tolist()



def test_an_fmu_exported_at_a_step_that_does_not_divide_the_log_takes_steps_of_it(drift,
                                                                                    tmp_path):
    """Exported with --step 0.3 ms (its internal RK4 step; the diagram logs at 1 ms), the
    FMU takes communication steps of 0.3 ms: its ticks are the 0.1 ms that divides both,
    and the walk is hrisim's (x' = the held noise: exact for any step on the 1 ms
    instants) wherever the two share a time."""
    source = drift[0]
    path, _ = export(tmp_path, source, "2", 0.5, [], "--step", "0.3 ms")
    fmu = simulate_fmu(path, fmi_type="CoSimulation", stop_time=0.48, step_size=3e-4,
                       output_interval=3e-4)
    assert np.allclose(np.diff(fmu["time"]), 3e-4, rtol=0, atol=1e-12)
    reference = load(source).simulate(method="rk4", step=3e-4, t_end=0.48)
    shared = np.arange(0, 0.48 + 1e-9, 3e-3)  # on both grids
    mine = np.column_stack([fmu[f"walk.out[{i}]"] for i in (1, 2)])
    at = [int(round(t / 3e-4)) for t in shared]
    ref_at = [int(round(t / 1e-3)) for t in shared]
    np.testing.assert_allclose(mine[at], reference["walk.out"][ref_at], rtol=0, atol=1e-12)

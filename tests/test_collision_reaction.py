"""Collision reaction: monitor, reactions, trajectory and wall against their equations, and the
scenario diagram (a trajectory into a wall) with every reaction strategy."""

from pathlib import Path

import numpy as np
import pytest
from hrisim.blocks.robot import collision, trajectory  # noqa: F401  (registers the blocks)
from hrisim.blocks.robot.model import arm_model
from hrisim.blocks.robot.params import load_robot

from hrisim.core.block import ParamError
from hrisim.core.diagram import load
from hrisim.testing import derivative, evaluate, make_block, update

ROOT = Path(__file__).resolve().parents[1]
ARM = arm_model(load_robot("planar3"))
Q_I = np.radians([-60.0, -30.0, 20.0])


def write(tmp_path, text):
    path = tmp_path / "diagram.yaml"
    path.write_text(text)
    return path


# -- CollisionMonitor ---------------------------------------------------------------------------
def test_monitor_has_no_feedthrough_and_starts_clear():
    m = make_block("CollisionMonitor", in_size={"r": 3}, threshold=0.5)
    assert m.feeds("detected") == () and m.feeds("t_detect") == ()
    assert m.sampling.period == 1e-3
    out = evaluate(m, r=[10, 10, 10])  # the output is the held state, not r
    assert out["detected"] == 0 and out["t_detect"] == -1


def test_monitor_sets_on_any_joint_and_keeps_the_first_detection_time():
    m = make_block("CollisionMonitor", in_size={"r": 3}, threshold=[0.5, 1.0, 2.0])
    assert np.array_equal(update(m, 0.2, z=[0, -1], r=[0.4, -0.9, 1.9]), [0, -1])
    assert np.array_equal(update(m, 0.2, z=[0, -1], r=[0, -1.1, 0]), [1, 0.2])
    assert np.array_equal(update(m, 0.3, z=[1, 0.2], r=[0.6, 0, 0]), [1, 0.2])
    # cleared earlier, set again: t_detect stays the first detection
    assert np.array_equal(update(m, 0.9, z=[0, 0.2], r=[0, 0, -2.5]), [1, 0.2])


def test_monitor_hysteresis_clears_only_below_release():
    m = make_block("CollisionMonitor", in_size={"r": 2}, threshold=1.0, release=0.4)
    set_, t0 = [1, 0.1], 0.5
    assert np.array_equal(update(m, t0, z=set_, r=[0.7, 0.0]), [1, 0.1])   # in the band: held
    assert np.array_equal(update(m, t0, z=set_, r=[0.3, -0.45]), [1, 0.1])  # one joint above
    assert np.array_equal(update(m, t0, z=set_, r=[0.3, -0.35]), [0, 0.1])  # all below: clear
    assert np.array_equal(update(m, t0, z=[0, 0.1], r=[0.7, 0.0]), [0, 0.1])  # band: stays clear
    no_band = make_block("CollisionMonitor", in_size={"r": 2}, threshold=1.0)
    assert np.array_equal(update(no_band, t0, z=set_, r=[0.99, 0]), [0, 0.1])


def test_monitor_latch_keeps_the_detection():
    m = make_block("CollisionMonitor", in_size={"r": 2}, threshold=1.0, release=0.4, latch=True)
    assert np.array_equal(update(m, 0.5, z=[1, 0.1], r=[0, 0]), [1, 0.1])
    assert np.array_equal(update(m, 0.5, z=[0, -1], r=[0, 0]), [0, -1])


def test_monitor_rejects_bad_thresholds():
    with pytest.raises(ParamError, match="release"):
        make_block("CollisionMonitor", threshold=1.0, release=2.0)
    with pytest.raises(ParamError, match="positive"):
        make_block("CollisionMonitor", threshold=0.0)


def test_monitor_in_a_diagram_samples_the_value_before_the_instant(tmp_path):
    # r = t (ramp); threshold 0.1234: the first instant with r(t_k^-) > 0.1234 is t = 0.124
    path = write(tmp_path, """
blocks:
  r: {type: Ramp, slope: 1}
  monitor: {type: CollisionMonitor, threshold: 0.1234, period: 1 ms}
connections: [r.y -> monitor.r]
solver: {t_end: 0.2}
""")
    res = load(path).simulate()
    first = int(np.argmax(res["monitor.detected"][:, 0] > 0.5))
    assert res.time[first] == pytest.approx(0.124)
    assert res["monitor.t_detect"][-1, 0] == pytest.approx(0.124)
    assert np.all(res["monitor.t_detect"][:first] == -1)


# -- CollisionReaction --------------------------------------------------------------------------
STATE = {"q": Q_I, "qdot": np.array([0.3, -0.2, 0.5]), "r": np.array([1.5, -0.5, 0.25]),
         "tau_nominal": np.array([7.0, 8.0, 9.0])}
G = ARM.eval("g", Q_I)


@pytest.mark.parametrize("strategy, expected", [
    ("none", STATE["tau_nominal"]),
    ("stop", G - 10.0 * STATE["qdot"]),
    ("gravity", G),
    ("reflex", G + 2.0 * STATE["r"] - 5.0 * STATE["qdot"]),
    ("retract", STATE["tau_nominal"]),
])
def test_reaction_laws(strategy, expected):
    block = make_block("CollisionReaction", strategy=strategy)
    before = evaluate(block, detected=0, **STATE)
    after = evaluate(block, detected=1, **STATE)
    assert np.allclose(before["tau"], STATE["tau_nominal"]) and before["time_scale"] == 1
    assert np.allclose(after["tau"], expected, atol=1e-12)
    assert after["time_scale"] == (-0.5 if strategy == "retract" else 1.0)


def test_reaction_matrix_gains_and_slowing_retract():
    K = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 2.0]])
    block = make_block("CollisionReaction", strategy="stop", K_stop=K.tolist())
    assert np.allclose(evaluate(block, detected=1, **STATE)["tau"], G - K @ STATE["qdot"])
    slow = make_block("CollisionReaction", strategy="retract", retract_scale=0.25)
    assert evaluate(slow, detected=1, **STATE)["time_scale"] == 0.25


def test_reaction_feedthrough_is_exact_per_strategy():
    feeds = {s: make_block("CollisionReaction", strategy=s) for s in collision.STRATEGIES}
    assert set(feeds["none"].feeds("tau")) == {"tau_nominal"}
    assert set(feeds["gravity"].feeds("tau")) == {"detected", "q", "tau_nominal"}
    assert set(feeds["reflex"].feeds("tau")) == {"detected", "q", "qdot", "r", "tau_nominal"}
    assert feeds["retract"].feeds("time_scale") == ("detected",)
    assert feeds["stop"].feeds("time_scale") == ()
    with pytest.raises(ParamError):
        make_block("CollisionReaction", strategy="brake")


# -- Trajectory ---------------------------------------------------------------------------------
def test_minimum_jerk_profile():
    A, B = np.array([0.2, -0.9]), np.array([0.6, -0.3])
    traj = make_block("Trajectory", waypoints=[A.tolist(), B.tolist()], durations=2.0)
    assert traj.feeds("x_des") == () and traj.feeds("xdot_des") == ("time_scale",)
    for s, h, dh in [(0.0, 0.0, 0.0), (0.5, 0.103515625, 1.0546875), (1.0, 0.5, 1.875),
                     (2.0, 1.0, 0.0), (3.0, 1.0, 0.0)]:
        out = evaluate(traj, x=[s])
        assert np.allclose(out["x_des"], A + h * (B - A)), s
        rate = 1.0 if s < 2 else 0.0
        assert np.allclose(out["xdot_des"], dh / 2.0 * (B - A) * rate), s
    # the velocity is the numerical derivative of the position
    e = 1e-6
    for s in (0.3, 1.1, 1.7):
        diff = (evaluate(traj, x=[s + e])["x_des"] - evaluate(traj, x=[s - e])["x_des"]) / (2 * e)
        assert np.allclose(evaluate(traj, x=[s])["xdot_des"], diff, atol=1e-6)


def test_trajectory_clock_rate_and_clamps():
    traj = make_block("Trajectory", waypoints=[[0.0], [1.0], [3.0]], durations=[1.0, 2.0])
    assert derivative(traj, x=[0.5], time_scale=0.5) == 0.5
    assert derivative(traj, x=[0.0], time_scale=-0.5) == 0.0   # at the start, no going back
    assert derivative(traj, x=[3.0], time_scale=0.5) == 0.0    # at the end, no going on
    assert derivative(traj, x=[3.0], time_scale=-0.5) == -0.5  # but it can reverse
    out = evaluate(traj, x=[2.0], time_scale=-0.5)              # middle of segment 2
    assert np.allclose(out["x_des"], 2.0) and np.allclose(out["xdot_des"], 2.0 / 2 * 1.875 * -0.5)
    assert np.allclose(evaluate(traj, x=[1.0])["xdot_des"], 0.0)  # rests at the waypoint
    late = make_block("Trajectory", waypoints=[[0.0], [1.0]], durations=1.0, t_start=0.5)
    assert np.array_equal(late.d.x0, [-0.5]) and late.time_events() == [1.5]
    assert evaluate(late, x=[-0.2])["x_des"] == 0 and evaluate(late, x=[-0.2])["s"] == -0.2
    assert derivative(late, x=[-0.5], time_scale=-1) == 0
    linear = make_block("Trajectory", waypoints=[[0.0], [1.0]], durations=1.0, t_start=0.5,
                        interpolation="linear")
    assert evaluate(linear, x=[-0.2])["xdot_des"] == 0      # waiting: x_des is constant
    assert evaluate(linear, x=[0.2])["xdot_des"] == 1


def test_linear_and_joint_space_trajectories():
    lin = make_block("Trajectory", waypoints=[[0, 0], [1, 2]], durations=2, interpolation="linear")
    assert np.allclose(evaluate(lin, x=[0.5])["x_des"], [0.25, 0.5])
    assert np.allclose(evaluate(lin, x=[0.5], time_scale=2)["xdot_des"], [1.0, 2.0])
    joint = make_block("Trajectory", waypoints=[[0, 0, 0], [1, 1, 1]], durations=1, space="joint")
    assert set(joint.d.outputs) == {"q_des", "qdot_des", "s"}
    with pytest.raises(ParamError, match="durations"):
        make_block("Trajectory", waypoints=[[0], [1], [2]], durations=[1, 1, 1])


def test_trajectory_reverses_in_a_diagram(tmp_path):
    # forwards for 1 s, then backwards at full speed: back at the start at 2 s, held after
    path = write(tmp_path, """
blocks:
  scale: {type: Step, t_step: 1, before: 1, after: -1}
  trajectory: {type: Trajectory, waypoints: [[0, 0], [1, 2]], durations: 2}
connections: [scale.y -> trajectory.time_scale]
solver: {t_end: 3, log_step: 0.5}
""")
    res = load(path).simulate()
    x = res["trajectory.x_des"]
    assert np.allclose(res["trajectory.s"][:, 0], [0, 0.5, 1.0, 0.5, 0, 0, 0], atol=1e-6)
    assert np.allclose(x[1], x[3], atol=1e-6) and np.allclose(x[4:], 0, atol=1e-6)
    assert np.allclose(x[2], [0.5, 1.0], atol=1e-6)


# -- the wall contact profile----------------------------------------------------------------------
def tcp(q, qdot):
    return ARM.eval("fk", q), ARM.eval("J", q) @ qdot


@pytest.mark.parametrize("qdot", [np.zeros(3), np.array([0.4, 0.1, -0.2]),
                                  np.array([-3.0, 0.0, 0.0])])
def test_wall_force_law(qdot):
    x, xdot = tcp(Q_I, qdot)
    normal = np.array([-1.0, 1.0]) / np.sqrt(2)
    position = x + 0.01 * normal                       # the TCP is 1 cm inside the wall
    block = make_block("ContactForce", profile="wall", position=position.tolist(),
                       normal=[-2.0, 2.0], stiffness=3000, damping=40)
    out = evaluate(block, q=Q_I, qdot=qdot)
    push = max(0.0, 3000 * 0.01 - 40 * normal @ xdot)
    assert out["penetration"] == pytest.approx(0.01)
    assert np.allclose(out["F"], push * normal)
    assert np.allclose(out["tau_ext"], ARM.eval("J", Q_I).T @ out["F"])
    if qdot[0] < -1:
        assert np.allclose(out["F"], 0)   # leaving fast: the wall does not pull


def test_wall_free_space_and_contact_point_on_a_link():
    x, _ = tcp(Q_I, np.zeros(3))
    free = make_block("ContactForce", profile="wall", position=(x + [0.01, 0]).tolist(),
                      normal=[-1, 0])
    out = evaluate(free, q=Q_I, qdot=[1.0, 1.0, 1.0])
    assert np.allclose(out["F"], 0) and out["penetration"] == pytest.approx(-0.01)
    elbow = ARM.point_function(2, "position")(Q_I, ARM.theta, 0.1).full().ravel()
    J2 = ARM.point_function(2, "jacobian")(Q_I, ARM.theta, 0.1).full()
    block = make_block("ContactForce", profile="wall", position=(elbow - [0, 0.02]).tolist(),
                       normal=[0, -1], stiffness=1000, damping=0, link=2, s=0.1)
    out = evaluate(block, q=Q_I, qdot=np.zeros(3))
    assert np.allclose(out["F"], [0, -20.0])
    assert np.allclose(out["tau_ext"], J2.T @ [0, -20.0]) and out["tau_ext"][2] == 0


def test_the_prescribed_profiles_have_no_penetration_and_the_wall_needs_a_position():
    step = make_block("ContactForce", profile="step", F=[0, -10])
    assert set(step.d.outputs) == {"tau_ext", "F"}
    out = evaluate(step, t=1.0, q=Q_I, qdot=np.zeros(3))
    assert np.allclose(out["tau_ext"], ARM.eval("J", Q_I).T @ [0, -10])
    with pytest.raises(ParamError, match="position"):
        make_block("ContactForce", profile="wall", normal=[0, 1])


# -- the scenario: a minimum-jerk motion into a wall, with each reaction --------------------------
DIAGRAM = ROOT / "diagrams" / "collision_reaction.yaml"
STRATEGIES = ("none", "stop", "gravity", "reflex", "retract")


def contact_figures(res):
    """Peak and final |F|, contact start (penetration crossing 0, interpolated), time with
    a contact force, detection time."""
    t = res.time
    depth = res["contact.penetration"][:, 0]
    force = np.linalg.norm(res["contact.F"], axis=1)
    k = int(np.argmax(depth > 0))
    start = t[k - 1] + (t[k] - t[k - 1]) * -depth[k - 1] / (depth[k] - depth[k - 1])
    return {"peak": force.max(), "final": force[-1], "start": start,
            "duration": np.sum(np.diff(t)[force[1:] > 0]),
            "t_detect": res["monitor.t_detect"][-1, 0], "force": force}


@pytest.fixture(scope="module")
def runs():
    return {s: load(DIAGRAM, variant=s).simulate() for s in STRATEGIES}


def test_every_strategy_detects_the_wall_and_ends_with_less_force_than_none(runs, capsys):
    figures = {s: contact_figures(res) for s, res in runs.items()}
    none = figures["none"]
    rows = ["strategy  peak |F| (N)  contact (s)  detection delay (ms)  final |F| (N)"]
    for s, f in figures.items():
        delay = f["t_detect"] - f["start"]
        rows.append(f"{s:8s}  {f['peak']:12.2f}  {f['duration']:11.3f}  {1e3 * delay:20.1f}"
                    f"  {f['final']:13.3f}")
        res = runs[s]
        before = res.time < f["start"]
        # nothing is detected in free motion: the observer models the friction
        assert np.abs(res["observer.r"][before]).max() < 1e-6
        assert np.all(res["monitor.detected"][before] == 0)
        assert 0 < delay < 0.02, s
        if s != "none":
            assert f["final"] < 0.01 * none["final"], s
            assert f["duration"] < none["duration"], s
    with capsys.disabled():
        print("\n" + "\n".join(rows))
    # without a reaction the impedance spring keeps pushing: K (x_des - x) ~ 14 N/m * 0.25 m
    assert 3.0 < none["final"] < 4.5
    assert none["duration"] == pytest.approx(6.0 - none["start"], abs=2e-3)


def test_each_reaction_does_what_it_says(runs):
    t_det = {s: runs[s]["monitor.t_detect"][-1, 0] for s in STRATEGIES}
    after = {s: runs[s].time > t_det[s] + 1e-9 for s in STRATEGIES}
    tau = {s: runs[s]["reaction.tau"] for s in STRATEGIES}
    g = np.array([ARM.eval("g", q) for q in runs["gravity"]["robot.q"][after["gravity"]]])
    assert np.allclose(tau["gravity"][after["gravity"]], g, atol=1e-9)
    # stop: brought to rest; reflex: moved away from the wall (along F = [-|F|, 0])
    assert np.abs(runs["stop"]["robot.qdot"][-1]).max() < 1e-3
    x_contact = runs["reflex"].at("robot.x", t_det["reflex"])[0]
    assert runs["reflex"]["robot.x"][-1, 0] < x_contact - 0.2
    # retract: the trajectory clock runs backwards to the start and the TCP follows it home
    retract = runs["retract"]
    assert np.all(retract["reaction.time_scale"][after["retract"]] == -0.5)
    s = retract["trajectory.s"][:, 0]
    assert s.max() < 2.0 and s[-1] == pytest.approx(0, abs=1e-9)
    assert np.allclose(retract["trajectory.x_des"][-1], [0.2807, -0.9352])
    # none: the nominal torque throughout
    assert np.array_equal(tau["none"], runs["none"]["motors.out"])

"""URDF chains: the parser (folding, limits, errors with file:line) and the spatial model
against the planar model and against closed-form properties."""

from pathlib import Path

import numpy as np
import pytest
from hrisim.blocks.robot.chain_model import ChainModel
from hrisim.blocks.robot.load import robot_model, urdf_model
from hrisim.blocks.robot.model import arm_model
from hrisim.blocks.robot.params import RobotFileError, load_robot
from hrisim.blocks.robot.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[1]
PLANAR3_URDF = ROOT / "diagrams" / "robots" / "planar3.urdf"

LINK = """  <link name="{name}"><inertial><origin xyz="{c} 0 0"/><mass value="{m}"/>
    <inertia ixx="{i}" ixy="0" ixz="0" iyy="{j}" iyz="0" izz="{j}"/></inertial></link>
"""
JOINT = """  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{x} 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
"""


L2 = LINK.format(name="l2", c=0.1, m=1.0, i=0.01, j=0.02)


def write(tmp_path, body: str, name="arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?>\n<robot name="arm">\n{body}</robot>\n')
    return path


def two_links(kind2="revolute", extra=""):
    return ('  <link name="base"/>\n' + JOINT.format(name="j1", kind="revolute", parent="base",
                                                  child="l1", x=0)
            + LINK.format(name="l1", c=0.2, m=2.0, i=0.01, j=0.02)
            + JOINT.format(name="j2", kind=kind2, parent="l1", child="l2", x=0.4)
            + LINK.format(name="l2", c=0.1, m=1.0, i=0.01, j=0.02) + extra)


def line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def test_planar3_urdf_has_the_dynamics_of_the_planar_model():
    planar = arm_model(load_robot("planar3"))
    spatial = urdf_model(PLANAR3_URDF)
    assert spatial.n == 3 and spatial.chain.tip == "tcp"
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qdot, tau = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 3)
        for name, args in (("M", (q,)), ("g", (q,)), ("CTqdot", (q, qdot)), ("C", (q, qdot)),
                           ("fd", (q, qdot, tau)), ("id", (q, qdot, tau)), ("T", (q, qdot)),
                           ("U", (q,))):
            np.testing.assert_allclose(spatial.eval(name, *args), planar.eval(name, *args),
                                       rtol=0, atol=1e-12, err_msg=name)
        # The planar arm's plane (x, y) is the URDF's (x, z).
        np.testing.assert_allclose(spatial.eval("fk", q)[[0, 2]], planar.eval("fk", q),
                                   atol=1e-12)
        np.testing.assert_allclose(spatial.eval("J", q)[[0, 2]], planar.eval("J", q),
                                   atol=1e-12)
        np.testing.assert_allclose(spatial.eval("Jdot_qdot", q, qdot)[[0, 2]],
                                   planar.eval("Jdot_qdot", q, qdot), atol=1e-12)


def test_fixed_joints_fold_their_mass_into_the_moving_body(tmp_path):
    # l2 split into two halves joined by a fixed joint is the same body as one link l2.
    whole = write(tmp_path, two_links(), "whole.urdf")
    split = write(tmp_path, '  <link name="base"/>\n'
                  + JOINT.format(name="j1", kind="revolute", parent="base", child="l1", x=0)
                  + LINK.format(name="l1", c=0.2, m=2.0, i=0.01, j=0.02)
                  + JOINT.format(name="j2", kind="revolute", parent="l1", child="l2", x=0.4)
                  + LINK.format(name="l2", c=0.1, m=0.5, i=0.005, j=0.01)
                  + JOINT.format(name="weld", kind="fixed", parent="l2", child="l2b", x=0.0)
                  + LINK.format(name="l2b", c=0.1, m=0.5, i=0.005, j=0.01), "split.urdf")
    a, b = ChainModel(load_urdf(whole)), ChainModel(load_urdf(split))
    assert b.n == 2 and b.chain.tip == "l2b"
    q, qdot = np.array([0.3, -1.1]), np.array([0.7, 0.2])
    for name, args in (("M", (q,)), ("g", (q,)), ("CTqdot", (q, qdot))):
        np.testing.assert_allclose(b.eval(name, *args), a.eval(name, *args), atol=1e-14)


def test_inertial_parameters_are_symbolic(tmp_path):
    # Doubling every mass and inertia doubles M and g: theta is an input, not a constant.
    model = urdf_model(PLANAR3_URDF)
    theta = model.theta.copy()
    body = theta[:-1].reshape(-1, 10)
    body[:, [0, 4, 5, 6, 7, 8, 9]] *= 2
    theta[:-1] = body.ravel()
    q = np.array([0.2, 0.4, -0.3])
    M = np.array(model.function("M")(q, theta))
    np.testing.assert_allclose(M, 2 * model.eval("M", q), rtol=1e-14)
    np.testing.assert_allclose(np.array(model.function("g")(q, theta)).ravel(),
                               2 * model.eval("g", q), rtol=1e-14)
    assert model.theta_names()[:2] == ["link1.m", "link1.cx"] and model.theta_names()[-1] == "g"


def test_limits_are_read_and_continuous_joints_have_none(tmp_path):
    panda = robot_model("panda")
    assert panda.limits["upper"][3] == -0.0698 and panda.limits["effort"][6] == 12
    assert panda.limits["velocity"][0] == 2.175
    planar = urdf_model(PLANAR3_URDF)
    assert np.all(np.isinf(planar.limits["lower"])) and np.all(np.isinf(planar.limits["upper"]))


def test_prismatic_joint_moves_the_body_along_its_axis(tmp_path):
    path = write(tmp_path, two_links("prismatic"))
    model = ChainModel(load_urdf(path))
    q = np.array([0.0, 0.25])
    # Tip l2 origin: joint 2 at x = 0.4 slid 0.25 along z.
    np.testing.assert_allclose(model.eval("fk", q), [0.4, 0.0, 0.25], atol=1e-15)
    # Gravity along -z pushes the slider with m2 g; nothing turns joint 1 (axis z).
    np.testing.assert_allclose(model.eval("g", q), [0.0, 1.0 * 9.81], atol=1e-12)


def test_base_and_tip_choose_a_sub_chain(tmp_path):
    path = write(tmp_path, two_links())
    model = robot_model({"urdf": str(path), "base": "l1", "tip": "l2"}, tmp_path)
    assert model.n == 1 and model.chain.joints[0].name == "j2"
    same = robot_model(f"urdf:{path.name}", tmp_path)
    assert same.n == 2


@pytest.mark.parametrize("body, needle, message", [
    (two_links("floating"), '<joint name="j2"', "type 'floating'"),
    (two_links().replace(L2, '  <link name="l2"/>\n'), '<link name="l2"', "has no <inertial>"),
])
def test_urdf_errors_name_file_and_line(tmp_path, body, needle, message):
    path = write(tmp_path, body)
    with pytest.raises(RobotFileError) as info:
        load_urdf(path)
    assert f"{path}:{line_of(path, needle)}:" in str(info.value)
    assert message in str(info.value)


def test_a_moving_joint_off_the_chain_is_held_and_its_mass_lumped(tmp_path):
    # j3 (about z through l1's origin) held at its default 0: l3's mass rides on body 1.
    path = write(tmp_path, two_links(extra=JOINT.format(
        name="j3", kind="revolute", parent="l1", child="l3", x=0)
        + LINK.format(name="l3", c=0.1, m=1.0, i=0.01, j=0.02)))
    chain = load_urdf(path, tip="l2")
    assert chain.held == {"j3": 0.0} and chain.notes == (
        "held off the chain: j3 at 0 rad (default: 0)",)
    np.testing.assert_allclose(chain.inertials[0, :4], [3.0, (2 * 0.2 + 0.1) / 3, 0, 0])


def test_invalid_xml_names_the_line(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(RobotFileError, match=rf"{path}:\d+: not valid XML"):
        load_urdf(path)


def test_model_parameter_errors_are_clear(tmp_path):
    with pytest.raises(RobotFileError, match="not found"):
        robot_model("urdf:missing.urdf", tmp_path)
    with pytest.raises(RobotFileError, match="unknown key 'tips'"):
        robot_model({"urdf": "a.urdf", "tips": "x"}, tmp_path)
    with pytest.raises(RobotFileError, match="Did you mean 'panda'"):
        robot_model("pandas")


def dh(theta, d, a, alpha, modified):
    """A Denavit-Hartenberg transform, standard or modified (Craig)."""
    ct, st, ca_, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    if modified:
        return np.array([[ct, -st, 0, a], [st * ca_, ct * ca_, -sa, -d * sa],
                         [st * sa, ct * sa, ca_, d * ca_], [0, 0, 0, 1]])
    return np.array([[ct, -st * ca_, st * sa, a * ct], [st, ct * ca_, -ct * sa, a * st],
                     [0, sa, ca_, d], [0, 0, 0, 1]])


def test_built_ins_have_the_published_kinematics_and_centres_of_mass():
    # Panda: modified DH with the flange 0.107 m out; the centres of mass of Gaz et al. are
    # in DH frame i. UR5: standard DH; the manufacturer's centres of mass in DH frame i.
    rng = np.random.default_rng(9)
    tables = {
        "panda": (True, [0.333, 0, 0.316, 0, 0.384, 0, 0], [0, 0, 0, 0.0825, -0.0825, 0, 0.088],
                  [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2],
                  [[3.875e-3, 2.081e-3, 0], [-3.141e-3, -2.872e-2, 3.495e-3],
                   [2.7518e-2, 3.9252e-2, -6.6502e-2], [-5.317e-2, 1.04419e-1, 2.7454e-2],
                   [-1.1953e-2, 4.1065e-2, -3.8437e-2], [6.0149e-2, -1.4117e-2, -1.0517e-2],
                   [1.0517e-2, -4.252e-3, 6.1597e-2]]),
        "ur5": (False, [0.089159, 0, 0, 0.10915, 0.09465, 0.0823], [0, -0.425, -0.39225, 0, 0, 0],
                [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0],
                [[0, -0.02561, 0.00193], [0.2125, 0, 0.11336], [0.15, 0, 0.0265],
                 [0, -0.0018, 0.01634], [0, 0.0018, 0.01634], [0, 0, -0.001159]]),
    }
    for name, (modified, d, a, alpha, com) in tables.items():
        model = robot_model(name)
        masses = model.theta[:-1].reshape(-1, 10)[:, 0]
        for _ in range(5):
            q = rng.uniform(-np.pi, np.pi, model.n)
            T, height = np.eye(4), 0.0
            for i in range(model.n):
                T = T @ dh(q[i], d[i], a[i], alpha[i], modified)
                height += masses[i] * (T @ np.append(com[i], 1.0))[2]
            if modified:
                T = T @ dh(0.0, 0.107, 0.0, 0.0, True)
            np.testing.assert_allclose(model.eval("pose", q), T, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(model.eval("U", q), model.theta[-1] * height, atol=1e-12)


def test_the_ur5_has_the_manufacturers_masses_and_the_documented_cylinder_inertias():
    # masses: Universal Robots' ROS 2 description (forearm 2.33 kg, wrist 3 0.1879 kg); the
    # inertias are solid cylinders of those masses, radius and length as the file says, the
    # axis along z of DH frame i: y of the URDF link frame where alpha_i = +-pi/2 (links 1,
    # 4 and 5), since link i's frame is DH frame i-1 turned by q_i
    model = robot_model("ur5")
    masses = model.theta[:-1].reshape(-1, 10)[:, 0]
    np.testing.assert_array_equal(masses, [3.7, 8.393, 2.33, 1.219, 1.219, 0.1879])
    import xml.etree.ElementTree as ET

    cylinders = {"shoulder_link": ("y", 0.06, 0.15), "upper_arm_link": ("x", 0.06, 0.425),
                 "forearm_link": ("x", 0.06, 0.39225), "wrist_1_link": ("y", 0.045, 0.12),
                 "wrist_2_link": ("y", 0.045, 0.12), "wrist_3_link": ("z", 0.045, 0.03)}
    root = ET.parse(ROOT / "blocks" / "robot" / "robots" / "ur5.urdf").getroot()
    for link, (axis, r, length) in cylinders.items():
        inertial = root.find(f"link[@name='{link}']/inertial")
        m = float(inertial.find("mass").get("value"))
        tensor = inertial.find("inertia")
        across, along = m * (3 * r**2 + length**2) / 12, m * r**2 / 2
        for name in ("ixx", "iyy", "izz"):
            expected = along if name[1] == axis else across
            assert float(tensor.get(name)) == pytest.approx(expected, rel=1e-9), (link, name)


def test_planar_arm_is_the_chain_model_on_a_planar_chain():
    # The planar model evaluates the chain algorithms on planar_chain (x-y plane, gravity -y),
    # its lengths and inertials taken from the planar theta; planar3.urdf is the same arm in
    # the x-z plane, read from a file: the two agree, for planar3 and for longer links.
    import casadi as ca
    from hrisim.blocks.robot import chain_model as cm
    from hrisim.blocks.robot.model import planar_chain

    planar, spatial = arm_model(load_robot("planar3")), urdf_model(PLANAR3_URDF)
    theta = ca.SX.sym("theta", 13)
    chain, inertial = planar_chain(theta, 3)
    assert chain.up == 1 and chain.tip == "tcp" and inertial.numel() == 31
    q, qdot, tau = (ca.SX.sym(s, 3) for s in ("q", "qdot", "tau"))
    fd = ca.Function("fd", [q, qdot, tau, theta],
                     [cm.dynamics(chain, "fd", {"q": q, "qdot": qdot, "tau": tau}, inertial)])
    U = ca.Function("U", [q, theta], [cm.dynamics(chain, "U", {"q": q}, inertial)])
    rng = np.random.default_rng(8)
    for _ in range(5):
        x = (rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 3))
        np.testing.assert_allclose(fd(*x, planar.theta).full().ravel(), spatial.eval("fd", *x),
                                   rtol=0, atol=1e-12)
        np.testing.assert_array_equal(fd(*x, planar.theta).full().ravel(), planar.eval("fd", *x))
    # Gravity acts along -y: the arm stretched up along +y has U = g sum m_i y_ci.
    stretched_up = np.array([np.pi / 2, 0, 0])
    masses, lengths = planar.params.masses, planar.params.lengths
    heights = np.concatenate([[0], np.cumsum(lengths[:2])]) + planar.params.com
    assert float(U(stretched_up, planar.theta)) == pytest.approx(9.81 * masses @ heights,
                                                                 rel=1e-14)
    # Lengths are part of theta: one Function serves an arm with other lengths. Stretched
    # along +x, the first joint holds g sum m_i x_ci, x_ci = l_1 + .. + l_{i-1} + c_i.
    longer = planar.theta.copy()
    longer[:3] *= 2
    x_c = np.concatenate([[0], np.cumsum(longer[:2])]) + planar.params.com
    g = planar.function("g")(np.zeros(3), longer).full().ravel()
    assert g[0] == pytest.approx(9.81 * masses @ x_c, rel=1e-14)

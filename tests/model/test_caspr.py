"""The CASPR reader on fixtures written from CASPR's published models (ACROBOT,
NIST RoboCrane, CoGiRo, CAROCA with its swivel pulleys): geometry, inertia
and initial pose as written; CASPR's conventions (Euler angles, attachment
reference, inertia reference, K) held to CASPR's own formulas; the defaults;
`caspr:PATH` as a robot; import-caspr and its round trip; bad XML refused in
one line."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load
from pydrake.multibody.tree import RotationalInertia

from cdpr_drake import cli
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.caspr import (
    CasprDefaults,
    initial_cable_lengths,
    pulley_fields,
    read_caspr,
    robot_fields,
)
from cdpr_drake.model.kinematics import cable_lengths, pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import load_robot, load_robot_config

DATA = Path(__file__).parents[1] / "data" / "caspr"
ACROBOT = DATA / "ACROBOT"
ROBOCRANE = DATA / "NIST_ROBOCRANE"
COGIRO = DATA / "CoGiRo"
CAROCA = DATA / "CAROCA"

# The published numbers (CASPR's model library), as the test expects them.
ACROBOT_A = [
    [0.095, 0.04, 1.165],
    [0.045, 0.1, 1.165],
    [0.045, 1.04, 1.165],
    [0.095, 1.095, 1.165],
    [1.035, 1.095, 1.165],
    [1.085, 1.04, 1.165],
    [1.09, 0.095, 1.165],
    [1.035, 0.045, 1.165],
]
ACROBOT_B = [
    [0.306, 0.0, 0.137],
    [0.0, 0.327, 0.013],
    [0.0, 0.025, 0.137],
    [0.302, 0.354, 0.011],
    [0.013, 0.354, 0.138],
    [0.329, 0.025, 0.012],
    [0.328, 0.332, 0.137],
    [0.028, 0.0, 0.012],
]
ROBOCRANE_A = [
    [-3.0, -1.7321, 3.0],
    [-3.0, -1.7321, 3.0],
    [3.0, -1.7321, 3.0],
    [3.0, -1.7321, 3.0],
    [0.0, 3.4642, 3.0],
    [0.0, 3.4642, 3.0],
]
ROBOCRANE_B = [
    [0.0, -0.866, 0.0],
    [-0.75, 0.433, 0.0],
    [0.0, -0.866, 0.0],
    [0.75, 0.433, 0.0],
    [-0.75, 0.433, 0.0],
    [0.75, 0.433, 0.0],
]
COGIRO_A = [
    [-7.1775, -5.4361, 5.3911],
    [-7.4594, -5.1504, 5.3999],
    [-7.3911, 5.194, 5.3976],
    [-7.1026, 5.4753, 5.4094],
    [7.2398, 5.3759, 5.4093],
    [7.5208, 5.0851, 5.42],
    [7.4461, -5.2539, 5.3874],
    [7.1608, -5.5342, 5.3973],
]
COGIRO_B = [
    [0.5032, -0.4928, 0.0],
    [-0.5097, 0.3508, 0.9976],
    [-0.5032, -0.27, 0.0],
    [0.496, 0.3561, 0.9996],
    [-0.5032, 0.4928, 0.0],
    [0.4998, -0.3404, 0.9991],
    [0.5021, 0.275, -0.0007],
    [-0.5045, -0.3463, 0.9976],
]
CAROCA_A = [
    [1.659, -2.85, 3.221],
    [1.35, -3.159, 3.221],
    [-1.35, -3.159, 3.221],
    [-1.659, -2.85, 3.221],
    [-1.659, 2.85, 3.221],
    [-1.35, 3.159, 3.221],
    [1.359, 3.159, 3.221],
    [1.659, 2.85, 3.221],
]
CAROCA_B = [
    [0.16, 0.14, 0.105],
    [-0.13, -0.21, -0.105],
    [0.13, -0.21, 0.105],
    [-0.16, 0.14, -0.105],
    [-0.16, -0.14, 0.105],
    [0.13, 0.21, -0.105],
    [-0.13, 0.21, 0.105],
    [0.16, -0.14, -0.105],
]
EYE = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def _config(path, cable_set=None):
    spec = f"caspr:{path}" + (f"#{cable_set}" if cable_set else "")
    return load_robot_config(spec)


# --- The four fixtures, as written -------------------------------------------


def test_acrobot_as_written():
    model = read_caspr(ACROBOT)
    assert (model.name, model.cable_set, model.cable_sets) == (
        "ACROBOT",
        "original",
        ("original",),
    )
    c = _config(ACROBOT)
    assert c.name == "ACROBOT"
    assert c.exit_points_W == ACROBOT_A
    assert c.anchor_points_P == ACROBOT_B
    assert (c.mass_kg, c.com_P) == (1.0, [0.1645, 0.177, 0.149])
    assert c.inertia_P_about_com == EYE
    assert c.max_tension_N == 80.0
    assert model.q_initial.tolist() == [0.5, 0.5, 0.5, 0.0, 0.0, 0.0]
    assert model.initial_xyz.tolist() == [0.5, 0.5, 0.5]
    assert model.initial_rxyz_deg.tolist() == [0.0, 0.0, 0.0]
    assert c.initial_pose.xyz == [0.5, 0.5, 0.5]
    assert c.initial_pose.rxyz_deg == [0.0, 0.0, 0.0]
    assert [k.force_min_N for k in model.cables] == [0.0] * 8
    assert c.pulleys == [] and c.pulley_radius_m == []
    assert load_robot(f"caspr:{ACROBOT}").num_cables == 8


def test_robocrane_as_written_two_cables_per_exit_point():
    model = read_caspr(ROBOCRANE / "NIST_RoboCrane_bodies.xml")  # the file itself
    c = _config(ROBOCRANE)
    assert c.name == "NIST_RoboCrane"
    assert c.exit_points_W == ROBOCRANE_A
    assert c.anchor_points_P == ROBOCRANE_B
    assert (c.mass_kg, c.com_P, c.inertia_P_about_com) == (1.0, [0.0] * 3, EYE)
    assert model.q_initial.tolist() == [0.0, 0.0, 1.5, 0.0, 0.0, 0.0]
    assert c.initial_pose.xyz == [0.0, 0.0, 1.5]
    # Per-cable force_max as written; the robot's one limit is the smallest.
    assert [k.force_max_N for k in model.cables] == [1000.0, 5000.0] + [
        1000.0,
        5000.0,
        5000.0,
        5000.0,
    ]
    assert c.max_tension_N == 1000.0
    assert any("force_max differs" in w for w in model.warnings())
    # Three exit points, each shared by two cables: a robot like any other.
    assert len({tuple(p) for p in c.exit_points_W}) == 3
    assert load_robot(f"caspr:{ROBOCRANE}").num_cables == 6


def test_cogiro_as_written_with_products_of_inertia():
    model = read_caspr(COGIRO)
    c = _config(COGIRO)
    assert c.exit_points_W == COGIRO_A
    assert c.anchor_points_P == COGIRO_B
    assert (c.mass_kg, c.com_P) == (91.058, [-0.034, -0.013, 0.264])
    # CASPR's matrix [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]].
    assert c.inertia_P_about_com == [
        [36.598, -0.453, 3.012],
        [-0.453, 35.982, -1.539],
        [3.012, -1.539, 25.439],
    ]
    assert model.q_initial.tolist() == [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    assert (c.initial_pose.xyz, c.initial_pose.rxyz_deg) == ([0.0, 0.0, 2.0], [0.0] * 3)
    assert [k.force_min_N for k in model.cables] == [100.0] * 8
    assert c.max_tension_N == 5000.0
    assert load_robot(f"caspr:{COGIRO}").num_cables == 8


def test_the_shipped_cogiro_is_casprs_model_as_imported():
    """robots/cogiro_caspr.yaml keeps the import's geometry, mass, inertia,
    initial pose and force range; only what CASPR lacks is its own."""
    imported = load_robot(f"caspr:{COGIRO}")
    shipped = load_robot("cogiro_caspr")
    for field in ("p_WA", "p_PB", "p_PScm", "I_Scm_P"):
        np.testing.assert_array_equal(getattr(shipped, field), getattr(imported, field))
    assert (shipped.mass, shipped.max_tension) == (imported.mass, imported.max_tension)
    assert (
        load_robot_config("cogiro_caspr").initial_pose == _config(COGIRO).initial_pose
    )


def test_caroca_pulley_set_as_written():
    model = read_caspr(CAROCA, "with_rotating_pulleys")
    assert model.default_cable_set == "original"
    assert model.cable_sets == ("original", "with_rotating_pulleys")
    c = _config(CAROCA, "with_rotating_pulleys")
    assert c.name == "CAROCA-with_rotating_pulleys"
    # The swivel pulleys as written, exit points at their fixed locations.
    assert c.exit_points_W == CAROCA_A
    assert c.anchor_points_P == CAROCA_B
    assert c.pulley_fixed_point_W == CAROCA_A
    assert c.pulley_radius_m == [0.045] * 8
    assert c.pulley_axis_W == [[0.0, 0.0, 1.0]] * 8
    assert c.pulleys == []
    assert (c.mass_kg, c.com_P) == (150.0, [0.0] * 3)
    assert c.inertia_P_about_com == [[6.5, 0, 0], [0, 20.0, 0], [0, 0, 22.5]]
    assert model.q_initial.tolist() == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert c.initial_pose.xyz == [0.0, 0.0, 1.0]
    assert c.max_tension_N == 1000.0
    # The default set has the same points without pulleys.
    original = _config(CAROCA)
    assert original.name == "CAROCA"
    assert original.exit_points_W == CAROCA_A and original.pulley_radius_m == []
    robot = load_robot(f"caspr:{CAROCA}#with_rotating_pulleys")
    assert robot.num_cables == 8 and robot.has_pulleys
    # The controller's model: point pulleys at the fixed locations.
    nominal = robot.nominal()
    assert nominal.is_ideal
    np.testing.assert_array_equal(nominal.p_WA, np.array(CAROCA_A))


def test_pulleys_are_read_without_a_warning(capsys):
    load_robot_config(f"caspr:{CAROCA}#with_rotating_pulleys")
    assert "base_rotating_pulley" not in capsys.readouterr().err
    assert read_caspr(CAROCA, "with_rotating_pulleys").warnings() == []
    assert read_caspr(CAROCA).warnings() == []


def test_a_set_with_some_pulleys_gives_the_others_point_pulleys():
    model = read_caspr(CAROCA, "with_rotating_pulleys")
    fields = pulley_fields(
        dataclasses.replace(
            model,
            cables=(dataclasses.replace(model.cables[0], pulley=None),)
            + model.cables[1:],
        )
    )
    assert fields["pulley_radius_m"] == [0.0] + [0.045] * 7
    assert fields["pulley_axis_W"][0] == [0.0, 0.0, 1.0]
    assert fields["pulley_fixed_point_W"] == CAROCA_A


def test_acrobot_import_and_the_default_robot_by_shift_and_scale():
    """docs/notes.md, section 4: the default robot's exit points are CASPR's
    shifted by −0.5675 m in x and y; its anchors are CASPR's centred on their
    bounding box and scaled per axis to the 0.18 × 0.17 × 0.07 m platform,
    written to 4 decimals."""
    caspr = _config(ACROBOT)
    ours = load_robot_config("acrobot")
    shift = np.array([0.5675, 0.5675, 0.0])
    np.testing.assert_allclose(
        np.array(caspr.exit_points_W) - shift, ours.exit_points_W, rtol=0, atol=1e-12
    )
    B = np.array(caspr.anchor_points_P)
    lo, hi = B.min(axis=0), B.max(axis=0)
    scaled = (B - (lo + hi) / 2) * np.array([0.18, 0.17, 0.07]) / (hi - lo)
    np.testing.assert_allclose(scaled, ours.anchor_points_P, rtol=0, atol=5e-5)
    # Not the same within a tolerance that hides a wrong axis or sign.
    assert np.abs(scaled - ours.anchor_points_P).max() > 1e-6


# --- CASPR's conventions, against CASPR's own formulas -----------------------

CONVENTION_BODIES = """<?xml version="1.0"?>
<bodies_system><links>
  <link_rigid num="1" name="convention test">
    <joint type="SPATIAL_EULER_XYZ" q_initial="0.1 -0.2 0.7 0.3 -0.5 0.9"
           q_min="-1 -1 0 -3 -3 -3" q_max="1 1 2 3 3 3"/>
    <physical>
      <mass>2.0</mass>
      <com_location>0.01 -0.02 0.03</com_location>
      <end_location>0 0 0</end_location>
      <inertia ref="joint">
        <Ixx>0.5</Ixx><Iyy>0.6</Iyy><Izz>0.7</Izz>
        <Ixy>0.01</Ixy><Ixz>-0.02</Ixz><Iyz>0.03</Iyz>
      </inertia>
    </physical>
    <parent><num>0</num><location>0.05 0.02 0.01</location></parent>
  </link_rigid>
</links></bodies_system>
"""

CORNERS = [(x, y, z) for z in (0.0, 2.0) for x in (-1.0, 1.0) for y in (-1.0, 1.0)]


def _convention_cables(kind="cable_linear_spring", reference="com"):
    cables = []
    for i, (x, y, z) in enumerate(CORNERS):
        K = f"<K>{1000 * (i + 1)}</K>" if kind == "cable_linear_spring" else ""
        cables.append(
            f'<{kind} name="c{i + 1}" attachment_reference="{reference}">'
            f"<properties>{K}<force_min>1</force_min>"
            f"<force_max>{100 + i}</force_max></properties>"
            f"<attachments><attachment><link>0</link><location>{x} {y} {z}"
            f"</location></attachment><attachment><link>1</link><location>"
            f"{0.1 * x} {0.1 * y} {0.05 * (z - 1)}</location></attachment>"
            f"</attachments></{kind}>"
        )
    return (
        '<cables default_cable_set="springs"><cable_set id="springs">'
        + "".join(cables)
        + "</cable_set></cables>"
    )


def _write(folder: Path, name: str, bodies: str, cables: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}_bodies.xml").write_text(bodies)
    (folder / f"{name}_cables.xml").write_text(cables)
    return folder


@pytest.fixture
def convention(tmp_path):
    return _write(tmp_path / "Conv", "Conv", CONVENTION_BODIES, _convention_cables())


def _caspr_R(alpha, beta, gamma):
    """CASPR's SphericalEulerXYZ.RelRotationMatrix: RevoluteX(α) RevoluteY(β)
    RevoluteZ(γ), each matrix as CASPR writes it."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(alpha), -s(alpha)], [0, s(alpha), c(alpha)]])
    Ry = np.array([[c(beta), 0, s(beta)], [0, 1, 0], [-s(beta), 0, c(beta)]])
    Rz = np.array([[c(gamma), -s(gamma), 0], [s(gamma), c(gamma), 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def test_euler_xyz_is_caspr_rotation_and_the_rxyz_pose(convention):
    model = read_caspr(convention)
    q = [0.1, -0.2, 0.7, 0.3, -0.5, 0.9]
    assert model.q_initial.tolist() == q
    assert model.q_min.tolist() == [-1, -1, 0, -3, -3, -3]
    np.testing.assert_allclose(
        model.initial_rxyz_deg, np.degrees(q[3:]), rtol=0, atol=1e-13
    )
    pose = _config(convention).initial_pose
    np.testing.assert_allclose(pose.xyz, [0.15, -0.18, 0.71], rtol=0, atol=1e-15)
    X_WP = pose_from_xyz_rxyz_deg(pose.xyz, pose.rxyz_deg)
    np.testing.assert_allclose(
        X_WP.rotation().matrix(), _caspr_R(*q[3:]), rtol=0, atol=1e-14
    )
    # Not Drake's RollPitchYaw order, which the test would not tell apart at
    # zero angles.
    from pydrake.math import RollPitchYaw

    rpy = RollPitchYaw(q[3:]).ToRotationMatrix().matrix()
    assert np.abs(rpy - _caspr_R(*q[3:])).max() > 0.1


def test_cable_lengths_are_caspr_lengths(convention):
    """CASPR's kinematics for one link on link 0 (SystemModelBodies and
    CableAttachmentBase): r_OP = Rᵀ (r_Parent + q_xyz) in frame k, r_OG = r_OP
    + r_G, r_GA = location for `com`, r_OA = R (r_OG + r_GA)."""
    model = read_caspr(convention)
    q = np.array([0.1, -0.2, 0.7, 0.3, -0.5, 0.9])
    R = _caspr_R(*q[3:])
    r_parent, r_G = np.array([0.05, 0.02, 0.01]), np.array([0.01, -0.02, 0.03])
    r_OG = R.T @ (r_parent + q[:3]) + r_G
    expected = []
    for x, y, z in CORNERS:
        r_GA = np.array([0.1 * x, 0.1 * y, 0.05 * (z - 1)])
        expected.append(np.linalg.norm(R @ (r_OG + r_GA) - [x, y, z]))
    robot = load_robot(f"caspr:{convention}")
    pose = robot.initial_pose
    X_WP = pose_from_xyz_rxyz_deg(pose.xyz, pose.rxyz_deg)
    np.testing.assert_allclose(cable_lengths(robot, X_WP), expected, atol=1e-12)
    np.testing.assert_allclose(initial_cable_lengths(model), expected, atol=1e-12)
    # The com reference: anchors in P are com_location + location.
    np.testing.assert_allclose(
        robot.p_PB,
        [
            [0.1 * x + 0.01, 0.1 * y - 0.02, 0.05 * (z - 1) + 0.03]
            for x, y, z in CORNERS
        ],
        atol=1e-15,
    )


def test_joint_reference_anchor_is_the_location(tmp_path):
    folder = _write(
        tmp_path / "J", "J", CONVENTION_BODIES, _convention_cables(reference="joint")
    )
    c = _config(folder)
    assert c.anchor_points_P == [
        [0.1 * x, 0.1 * y, 0.05 * (z - 1)] for x, y, z in CORNERS
    ]


def test_inertia_about_the_joint_is_moved_to_the_centre_of_mass(convention):
    c = _config(convention)
    I_O = RotationalInertia(0.5, 0.6, 0.7, 0.01, -0.02, 0.03)
    # Drake's own parallel-axis shift, from the joint to the centre of mass.
    I_G = I_O.ShiftToCenterOfMass(2.0, [0.01, -0.02, 0.03]).CopyToFullMatrix3()
    np.testing.assert_allclose(c.inertia_P_about_com, I_G, rtol=0, atol=1e-15)


def test_linear_spring_K_is_EA_and_ideal_cables_get_the_scaled_default(convention):
    c = _config(convention)
    assert c.cable_EA_N == [1000.0 * (i + 1) for i in range(8)]
    assert c.max_tension_N == 100.0  # the smallest force_max
    # An ideal cable's EA: (1/3) Σ EA / l_i = m ω_c² at the initial pose.
    model = read_caspr(COGIRO)
    fields = robot_fields(model)
    (EA,) = fields["cable_EA_N"]
    l = initial_cable_lengths(model)
    assert EA * np.sum(1 / l) / 3 == pytest.approx(91.058 * 100.0**2, rel=5e-3)
    # Damping: EA / l_i times 4 ms per cable.
    np.testing.assert_allclose(
        fields["cable_damping_Ns_per_m"], EA / l * 0.004, rtol=5e-3
    )
    # Winches scaled by the frame (15.0 m wide here) over the default 1.2 m.
    frame = np.ptp(np.array(COGIRO_A), axis=0).max()
    assert fields["winch"]["max_velocity_m_per_s"] == pytest.approx(
        0.5 * frame / 1.2, rel=5e-3
    )
    assert fields["tension_sensor"]["max_N"] == 5000.0


def test_defaults_are_overridable():
    model = read_caspr(COGIRO)
    base = robot_fields(model)
    slower = robot_fields(model, CasprDefaults(cable_mode_rad_per_s=50.0))
    assert slower["cable_EA_N"][0] == pytest.approx(base["cable_EA_N"][0] / 4, 5e-3)


# --- import-caspr -------------------------------------------------------------


@pytest.mark.parametrize(
    "folder, cable_set",
    [(ACROBOT, None), (COGIRO, None), (CAROCA, "with_rotating_pulleys")],
)
def test_import_writes_a_yaml_that_loads_back_to_the_same_robot(
    tmp_path, folder, cable_set
):
    out = tmp_path / "robot.yaml"
    argv = ["import-caspr", str(folder), "--out", str(out)]
    if cable_set:
        argv += ["--cable-set", cable_set]
    assert cli.main(argv) == 0
    assert out.read_text().startswith("# ")
    spec = f"caspr:{folder}" + (f"#{cable_set}" if cable_set else "")
    assert load_robot_config(str(out)) == load_robot_config(spec)
    a, b = load_robot(str(out)), load_robot(spec)
    for name in ("p_WA", "p_PB", "p_PScm", "I_Scm_P", "EA", "damping"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert yaml_load(filename=str(out))["name"] == a.name


def test_caspr_robot_in_the_workspace_command(tmp_path, capsys):
    argv = ["workspace", "--robot", f"caspr:{COGIRO}", "--resolution", "3"]
    assert cli.main([*argv, "--tau-min", "100", "--out", str(tmp_path)]) == 0
    assert "of CoGiRo" in capsys.readouterr().out


# --- Bad XML: one line naming the element, exit status 2 -------------------------


def _bad(tmp_path, name, which, old, new):
    """CoGiRo's fixture with `old` replaced by `new` in one file."""
    text = {k: (COGIRO / f"CoGiRo_{k}.xml").read_text() for k in ("bodies", "cables")}
    assert old in text[which]
    text[which] = text[which].replace(old, new)
    return _write(tmp_path / name, "Bad", text["bodies"], text["cables"])


EXTRA = "<attachment><link>1</link><location>0 0 0</location></attachment>"
BAD = [
    ("no_mass", "bodies", "<mass>91.058</mass>", "",
     "<physical>: expected a <mass> element"),
    ("wrong_joint", "bodies", "SPATIAL_EULER_XYZ", "PLANAR_XY",
     "<joint> type: expected 'SPATIAL_EULER_XYZ', got 'PLANAR_XY'"),
    ("two_links", "bodies", "</links>", '<link_rigid num="2"/></links>',
     "expected one <link_rigid> (a single-link robot), got <link_rigid>, "
     "<link_rigid>"),
    ("no_link", "bodies", "link_rigid", "link_flexible",
     "expected one <link_rigid> (a single-link robot), got <link_flexible>"),
    ("short_q", "bodies", 'q_initial="0 0 2.0 0 0 0"', 'q_initial="0 0 2"',
     "<joint> q_initial: expected 6 numbers, got '0 0 2'"),
    ("text_mass", "bodies", "91.058", "heavy",
     "<mass>: expected a number, got 'heavy'"),
    ("inertia_ref", "bodies", 'ref="com"', 'ref="world"',
     "<inertia> ref: expected 'com' or 'joint', got 'world'"),
    ("parent_link", "bodies", "<num>0</num>", "<num>1</num>",
     "<parent>/<num>: expected 0 (the frame), got 1"),
    ("no_force_max", "cables", "<force_max>5000</force_max>", "",
     "<cable_ideal> 1 ('cable 1')/<properties>: expected a <force_max> element"),
    ("vsd_cable", "cables", "cable_ideal", "cable_vsd_polynomial",
     "cable 1 is <cable_vsd_polynomial>; expected one of"),
    ("three_attachments", "cables", "</attachments>", EXTRA + "</attachments>",
     "<attachments>: expected two (frame, then platform: one straight segment)"),
    ("link_two", "cables", "<link>1</link>", "<link>2</link>",
     "expected one attachment on link 0 (the frame) and one on link 1"),
    ("default_set", "cables", 'default_cable_set="original"',
     'default_cable_set="x"', "default_cable_set: expected one of ['original']"),
    ("negative_force", "cables", "<force_min>100.0</force_min>",
     "<force_min>-1</force_min>", "expected 0 ≤ force_min ≤ force_max"),
    ("not_xml", "cables", "</cables>", "", "not well-formed XML"),
]  # fmt: skip


@pytest.mark.parametrize(
    "name, which, old, new, fragment", BAD, ids=[b[0] for b in BAD]
)
def test_bad_xml_is_one_line_naming_the_element(
    tmp_path, capsys, name, which, old, new, fragment
):
    folder = _bad(tmp_path, name, which, old, new)
    with pytest.raises(ConfigError) as e:
        read_caspr(folder)
    assert fragment in str(e.value)
    assert "\n" not in str(e.value)
    out = tmp_path / "robot.yaml"
    assert cli.main(["import-caspr", str(folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err
    assert not out.exists()


def test_unknown_cable_set_and_missing_files(tmp_path):
    with pytest.raises(
        ConfigError,
        match=r"cable set: expected one of \['original', "
        r"'with_rotating_pulleys'\], got 'nope'",
    ):
        read_caspr(CAROCA, "nope")
    with pytest.raises(ConfigError, match="no such file or folder"):
        read_caspr(tmp_path / "missing")
    (tmp_path / "Only_bodies.xml").write_text(CONVENTION_BODIES)
    with pytest.raises(ConfigError, match="Only_cables.xml"):
        read_caspr(tmp_path / "Only_bodies.xml")
    with pytest.raises(ConfigError, match="expected one <name>_bodies.xml"):
        read_caspr(DATA)

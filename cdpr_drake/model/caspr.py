"""Robots in CASPR's XML: a reader from a `<name>_bodies.xml` and
`<name>_cables.xml` pair to the fields of a robot file.

CASPR (the MATLAB toolbox for cable-driven parallel robots) describes a robot
in two files: the bodies file holds the links, their joints and inertia, the
cables file one or more named cable sets (`<cable_set id=...>`), one of them
the default (`<cables default_cable_set=...>`). This module reads the robots
this program can simulate: one rigid link on a 6-DoF joint, cables of one
straight segment from the frame (link 0) to the platform (link 1).

What is read, and how CASPR means it (its MATLAB model classes):
- `<joint type="SPATIAL_EULER_XYZ" q_initial="x y z a b c">`: the platform
  frame P sits at (x, y, z) + the parent's `<location>` in the world frame
  (CASPR's frame 0, +z up, taken as W unchanged), rotated by
  R = Rx(a) Ry(b) Rz(c), angles in radians: rotations about the moving axes
  X, then Y, then Z, the convention of this program's `rxyz_deg` poses (ViSP's
  Rxyz). q_initial is the robot's initial pose; q_min and q_max, where given,
  its joint box.
- `<mass>`, `<com_location>` (in P), `<inertia ref="com">` about the centre
  of mass, or `ref="joint"` about P's origin (moved to the centre of mass by
  the parallel-axis theorem, as CASPR does). The entries Ixx, Iyy, Izz, Ixy,
  Ixz, Iyz are the entries of the inertia matrix as CASPR builds it,
  [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]: Ixy is the matrix
  entry, not a product of inertia of the opposite sign.
- A cable's `attachment_reference="joint"` gives its platform attachment in P
  (from the joint); `"com"` gives it from the centre of mass, so the anchor in
  P is com_location + location. The base attachment (link 0) is in W.
- `<cable_ideal>`: force_min and force_max; `<cable_linear_spring>` adds K, a
  stiffness per unit length (CASPR's stiffness is K / length), which is this
  program's axial stiffness EA, in N.
- `<base_rotating_pulley>` (fixed_location, pulley_radius,
  cable_entry_vector) in place of the base attachment: the cable's swivel
  pulley, the robot's pulley_fixed_point_W, pulley_radius_m and
  pulley_axis_W (CASPR's ComputePulleyLeavingLocation and this program's
  model/pulleys.py are the same pulley kinematics); the exit point is its
  fixed_location, where the controller's nominal model puts a point
  pulley. Cables of the same set without one get radius 0 (a point pulley
  at the base attachment).

What CASPR lacks gets a default scaled to the robot (`CasprDefaults`, every
one overridable, and each written into the YAML of `import-caspr`, where it
can be edited):
- Cable stiffness EA of an ideal cable: the value that puts the cables' mean
  translational stiffness at the initial pose, (1/3) Σ EA / l_i, at
  m ω_c² with ω_c = 100 rad/s, the default robot's cable mode: every robot
  then sags about g / ω_c² ≈ 1 mm under its weight and needs the same
  integrator steps per second as the default robot. But at least 50 times
  the smallest force_max, so that no cable stretches more than 2 % at its
  rated force (as rope does): a light platform on strong cables (CASPR's
  placeholder masses) gets stiffer cables than its weight asks for.
- Damping while taut: EA / l_i times 4 ms per cable (the default robot's ratio
  of damping to stiffness), a damping ratio near 0.2 for the cable mode.
- Winch limits: the default robot's 0.5 m/s and 5 m/s², scaled by the size of
  the frame (the largest side of the exit points' bounding box) over its
  1.2 m, so a winch crosses the frame in the same time; a 0.1 s velocity loop.
- Tension sensors: from −1/3 to 1 times the smallest force_max; accuracy and
  repeatability the default robot's fractions of its platform's weight
  (0.24 N and 0.01 N of 3.5 kg · g), since CASPR's force_max is often a
  round number far above the platform's weight while the tensions, and so
  the TCA's threshold, follow the weight.
- max_tension_N, one number for all cables here: the smallest force_max (a
  warning says so where they differ). force_min is kept in the model read
  (`CasprModel`) but is no robot field: a scenario's tension bounds
  (tca.tau_threshold_N, pretension_min_N) play its part.
- platform_size_m (drawing only): the anchors' bounding box, each side at
  least a tenth of the largest.

A robot is named in a scenario or on the command line as `caspr:PATH`, PATH a
folder that holds one `<name>_bodies.xml` with its `<name>_cables.xml`, or the
bodies file itself; `caspr:PATH#ID` picks the cable set ID instead of the
default.
"""

import dataclasses
import math
import sys
import textwrap
from pathlib import Path

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.safe_load import parse_xml

CASPR_PREFIX = "caspr:"
# CASPR's default gravity, and this program's (kinematics.GRAVITY_W).
GRAVITY_M_PER_S2 = 9.81
JOINT_TYPE = "SPATIAL_EULER_XYZ"
CABLE_KINDS = ("cable_ideal", "cable_linear_spring")
INERTIA_NAMES = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


@dataclasses.dataclass(frozen=True)
class CasprPulley:
    """A base_rotating_pulley as written: where the cable enters it (fixed in
    W), its radius, and the direction of the cable entering it (in W)."""

    p_WF: np.ndarray
    radius_m: float
    entry_vector_W: np.ndarray


@dataclasses.dataclass(frozen=True)
class CasprCable:
    """One cable as written. p_WA is its base attachment (or its pulley's
    fixed location), location its platform attachment as written, p_PB that
    attachment in P (from the joint, whatever the reference)."""

    name: str
    kind: str  # "cable_ideal" or "cable_linear_spring"
    attachment_reference: str  # "joint" or "com"
    p_WA: np.ndarray
    location: np.ndarray
    p_PB: np.ndarray
    force_min_N: float
    force_max_N: float
    K_N: float | None  # cable_linear_spring's K (EA), None for an ideal cable
    pulley: CasprPulley | None


@dataclasses.dataclass(frozen=True)
class CasprModel:
    """A CASPR robot as read: one rigid link and one cable set."""

    name: str  # the files' stem, e.g. "ACROBOT"
    link_name: str
    bodies_file: Path
    cables_file: Path
    cable_set: str
    default_cable_set: str
    cable_sets: tuple[str, ...]
    mass_kg: float
    com_P: np.ndarray
    inertia_ref: str  # as written: "com" or "joint"
    I_Scm_P: np.ndarray  # about the centre of mass, axes of P
    q_initial: np.ndarray  # (6,) x, y, z in m, then a, b, c in rad
    q_min: np.ndarray | None
    q_max: np.ndarray | None
    p_W_parent: np.ndarray  # the parent's <location>
    cables: tuple[CasprCable, ...]

    @property
    def num_cables(self) -> int:
        return len(self.cables)

    @property
    def initial_xyz(self) -> np.ndarray:
        """The position of P's origin in W at q_initial."""
        return self.p_W_parent + self.q_initial[:3]

    @property
    def initial_rxyz_deg(self) -> np.ndarray:
        """q_initial's Euler angles in degrees (R = Rx(a) Ry(b) Rz(c))."""
        return np.degrees(self.q_initial[3:])

    @property
    def R_WP_initial(self) -> np.ndarray:
        """R = Rx(a) Ry(b) Rz(c) at q_initial, as CASPR's SphericalEulerXYZ."""
        return rotation_xyz(*self.q_initial[3:])

    def warnings(self) -> list[str]:
        """What the reading leaves out or simplifies, one line each."""
        out = []
        force_max = [c.force_max_N for c in self.cables]
        if min(force_max) != max(force_max):
            out.append(
                f"caspr: {self.name}: force_max differs between cables "
                f"({min(force_max):g} to {max(force_max):g} N); max_tension_N "
                "is the smallest"
            )
        return out


def rotation_xyz(a: float, b: float, c: float) -> np.ndarray:
    """Rx(a) Ry(b) Rz(c), angles in radians."""
    ca, sa, cb, sb, cc, sc = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(c),
        math.sin(c),
    )
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    Ry = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
    Rz = np.array([[cc, -sc, 0.0], [sc, cc, 0.0], [0.0, 0.0, 1.0]])
    return Rx @ Ry @ Rz


# --- Locating the files -----------------------------------------------------


def is_caspr_spec(name_or_path: str) -> bool:
    """Whether a robot name is a CASPR model, `caspr:PATH[#ID]`."""
    return isinstance(name_or_path, str) and name_or_path.startswith(CASPR_PREFIX)


def parse_spec(spec: str) -> tuple[str, str | None]:
    """(PATH, cable set or None) of `caspr:PATH[#ID]` (the prefix optional)."""
    text = spec[len(CASPR_PREFIX) :] if is_caspr_spec(spec) else spec
    path, _, cable_set = text.partition("#")
    if not path:
        raise ConfigError(
            f"robot: expected caspr:PATH, a CASPR model folder or bodies file, "
            f"got {spec!r}"
        )
    return path, (cable_set or None)


def caspr_files(path) -> tuple[Path, Path]:
    """The (bodies, cables) files of a CASPR model: PATH is a folder holding
    one `<name>_bodies.xml` and its `<name>_cables.xml`, or either file."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"robot: cannot read {path} (no such file or folder)")
    if path.is_dir():
        bodies = sorted(path.glob("*_bodies.xml"))
        if len(bodies) != 1:
            raise ConfigError(
                f"robot: expected one <name>_bodies.xml in {path}, found {len(bodies)}"
            )
        bodies = bodies[0]
    elif path.name.endswith("_bodies.xml"):
        bodies = path
    elif path.name.endswith("_cables.xml"):
        bodies = path.with_name(path.name[: -len("_cables.xml")] + "_bodies.xml")
    else:
        raise ConfigError(
            f"robot: expected a CASPR model folder or a <name>_bodies.xml file, "
            f"got {path}"
        )
    stem = bodies.name[: -len("_bodies.xml")]
    cables = bodies.with_name(f"{stem}_cables.xml")
    for f in (bodies, cables):
        if not f.is_file():
            raise ConfigError(f"robot: cannot read file {f} (no such file)")
    return bodies, cables


# --- Reading XML --------------------------------------------------------------


def _child(element, tag: str, where: str):
    found = element.find(tag)
    if found is None:
        raise ConfigError(f"{where}: expected a <{tag}> element")
    return found


def _numbers(text, n: int | None, where: str) -> np.ndarray:
    parts = (text or "").split()
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        values = None
    if values is None or (n is not None and values.size != n) or values.size == 0:
        want = "a number" if n == 1 else f"{n} numbers" if n else "numbers"
        raise ConfigError(f"{where}: expected {want}, got {text!r}")
    if not np.all(np.isfinite(values)):
        raise ConfigError(f"{where}: expected finite numbers, got {text!r}")
    return values


def _number(element, tag: str, where: str) -> float:
    return float(_numbers(_child(element, tag, where).text, 1, f"{where}/<{tag}>")[0])


def _vector(element, tag: str, where: str) -> np.ndarray:
    return _numbers(_child(element, tag, where).text, 3, f"{where}/<{tag}>")


def _attribute(element, name: str, where: str) -> str:
    value = element.get(name)
    if value is None or not value.strip():
        raise ConfigError(f"{where}: expected the attribute {name}")
    return value.strip()


def _read_bodies(path: Path) -> dict:
    root = parse_xml(path, "robot")
    where = f"robot: {path}: <bodies_system>"
    if root.tag != "bodies_system":
        raise ConfigError(f"{where}: expected the root element, got <{root.tag}>")
    links = _child(root, "links", where)
    where += "/<links>"
    kinds = [child.tag for child in links]
    if kinds != ["link_rigid"]:
        raise ConfigError(
            f"{where}: expected one <link_rigid> (a single-link robot), got "
            f"{', '.join(f'<{k}>' for k in kinds) or 'none'}"
        )
    link = links[0]
    where += "/<link_rigid>"
    if link.get("num", "").strip() != "1":
        raise ConfigError(f'{where}: expected num="1", got {link.get("num")!r}')
    joint = _child(link, "joint", where)
    joint_type = _attribute(joint, "type", f"{where}/<joint>")
    if joint_type != JOINT_TYPE:
        raise ConfigError(
            f"{where}/<joint> type: expected {JOINT_TYPE!r}, got {joint_type!r}"
        )
    q = {
        name: _numbers(joint.get(name), 6, f"{where}/<joint> {name}")
        for name in ("q_initial", "q_min", "q_max")
        if name == "q_initial" or joint.get(name) is not None
    }
    physical = _child(link, "physical", where)
    pw = f"{where}/<physical>"
    mass = _number(physical, "mass", pw)
    if mass <= 0:
        raise ConfigError(f"{pw}/<mass>: expected a positive mass, got {mass:g}")
    com = _vector(physical, "com_location", pw)
    inertia = _child(physical, "inertia", pw)
    iw = f"{pw}/<inertia>"
    ref = _attribute(inertia, "ref", iw)
    if ref not in ("com", "joint"):
        raise ConfigError(f"{iw} ref: expected 'com' or 'joint', got {ref!r}")
    xx, yy, zz, xy, xz, yz = (_number(inertia, n, iw) for n in INERTIA_NAMES)
    I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if ref == "joint":  # CASPR's parallel-axis move to the centre of mass
        I = I - mass * (com @ com * np.eye(3) - np.outer(com, com))
    parent = _child(link, "parent", where)
    parent_num = _number(parent, "num", f"{where}/<parent>")
    if parent_num != 0:
        raise ConfigError(
            f"{where}/<parent>/<num>: expected 0 (the frame), got {parent_num:g}"
        )
    return dict(
        link_name=link.get("name", ""),
        mass_kg=mass,
        com_P=com,
        inertia_ref=ref,
        I_Scm_P=I,
        q_initial=q["q_initial"],
        q_min=q.get("q_min"),
        q_max=q.get("q_max"),
        p_W_parent=_vector(parent, "location", f"{where}/<parent>"),
    )


def _read_cable(element, index: int, com: np.ndarray, where: str) -> CasprCable:
    name = element.get("name", "")
    where = f"{where}/<{element.tag}> {index + 1} ({name!r})"
    reference = _attribute(element, "attachment_reference", where)
    if reference not in ("joint", "com"):
        raise ConfigError(
            f"{where} attachment_reference: expected 'joint' or 'com', got "
            f"{reference!r}"
        )
    properties = _child(element, "properties", where)
    pw = f"{where}/<properties>"
    force_min = _number(properties, "force_min", pw)
    force_max = _number(properties, "force_max", pw)
    if not 0 <= force_min <= force_max or force_max <= 0:
        raise ConfigError(
            f"{pw}: expected 0 ≤ force_min ≤ force_max and force_max > 0, got "
            f"{force_min:g} and {force_max:g}"
        )
    K = None
    if element.tag == "cable_linear_spring":
        K = _number(properties, "K", pw)
        if K <= 0:
            raise ConfigError(f"{pw}/<K>: expected a positive stiffness, got {K:g}")
    attachments = list(_child(element, "attachments", where))
    aw = f"{where}/<attachments>"
    tags = [a.tag for a in attachments]
    if len(attachments) != 2:
        raise ConfigError(
            f"{aw}: expected two (frame, then platform: one straight segment), "
            f"got {len(attachments)}"
        )
    base, platform, pulley = None, None, None
    for k, a in enumerate(attachments):
        if a.tag == "base_rotating_pulley":
            if k != 0:
                raise ConfigError(
                    f"{aw}/<base_rotating_pulley>: expected it first (the base)"
                )
            fw = f"{aw}/<base_rotating_pulley>"
            radius = _number(a, "pulley_radius", fw)
            if radius < 0:
                raise ConfigError(
                    f"{fw}/<pulley_radius>: expected a radius ≥ 0, got {radius:g}"
                )
            pulley = CasprPulley(
                p_WF=_vector(a, "fixed_location", fw),
                radius_m=radius,
                entry_vector_W=_vector(a, "cable_entry_vector", fw),
            )
            base = pulley.p_WF
        elif a.tag == "attachment":
            link = _number(a, "link", f"{aw}/<attachment>")
            location = _vector(a, "location", f"{aw}/<attachment>")
            if link == 0 and base is None:
                base = location
            elif link == 1 and platform is None:
                platform = location
            else:
                raise ConfigError(
                    f"{aw}/<attachment>/<link>: expected one attachment on link 0 "
                    f"(the frame) and one on link 1 (the platform), got {tags} "
                    f"with link {link:g}"
                )
        else:
            raise ConfigError(
                f"{aw}: expected <attachment> or <base_rotating_pulley>, got <{a.tag}>"
            )
    if base is None or platform is None:
        raise ConfigError(f"{aw}: expected one attachment on link 0 and one on link 1")
    p_PB = platform if reference == "joint" else com + platform
    return CasprCable(
        name=name,
        kind=element.tag,
        attachment_reference=reference,
        p_WA=base,
        location=platform,
        p_PB=p_PB,
        force_min_N=force_min,
        force_max_N=force_max,
        K_N=K,
        pulley=pulley,
    )


def _read_cables(path: Path, cable_set: str | None, com: np.ndarray) -> dict:
    root = parse_xml(path, "robot")
    where = f"robot: {path}: <cables>"
    if root.tag != "cables":
        raise ConfigError(f"{where}: expected the root element, got <{root.tag}>")
    sets = [s for s in root if s.tag == "cable_set"]
    ids = [s.get("id", "") for s in sets]
    if not sets:
        raise ConfigError(f"{where}: expected a <cable_set> element")
    default = root.get("default_cable_set") or ids[0]
    chosen = cable_set or default
    if chosen not in ids:
        what = "default_cable_set" if cable_set is None else "cable set"
        raise ConfigError(f"{where} {what}: expected one of {ids}, got {chosen!r}")
    element = sets[ids.index(chosen)]
    where += f"/<cable_set id={chosen!r}>"
    cables = []
    for i, c in enumerate(element):
        if c.tag not in CABLE_KINDS:
            raise ConfigError(
                f"{where}: cable {i + 1} is <{c.tag}>; expected one of "
                f"{['<' + k + '>' for k in CABLE_KINDS]}"
            )
        cables.append(_read_cable(c, i, com, where))
    if not cables:
        raise ConfigError(f"{where}: expected at least one cable")
    return dict(
        cable_set=chosen,
        default_cable_set=default,
        cable_sets=tuple(ids),
        cables=tuple(cables),
    )


def read_caspr(path, cable_set: str | None = None) -> CasprModel:
    """Reads a CASPR model (a folder or its bodies file) with one cable set
    (its default if None). Bad input raises ConfigError, one line naming the
    file and the element."""
    bodies_file, cables_file = caspr_files(path)
    bodies = _read_bodies(bodies_file)
    cables = _read_cables(cables_file, cable_set, bodies["com_P"])
    return CasprModel(
        name=bodies_file.name[: -len("_bodies.xml")],
        bodies_file=bodies_file,
        cables_file=cables_file,
        **bodies,
        **cables,
    )


# --- From CASPR to this program's robot fields -------------------------------


@dataclasses.dataclass
class CasprDefaults:
    """What CASPR does not say, and the rules that scale it to a robot (the
    module's docstring gives the reasons). The reference values are the
    default robot's."""

    cable_mode_rad_per_s: float = 100.0
    max_strain: float = 0.02
    damping_time_s: float = 0.004
    reference_frame_size_m: float = 1.2
    reference_max_velocity_m_per_s: float = 0.5
    reference_max_acceleration_m_per_s2: float = 5.0
    winch_time_constant_s: float = 0.1
    sensor_min_fraction: float = -1.0 / 3.0
    # Of the platform's weight, N per N.
    sensor_accuracy_fraction: float = 0.24 / (3.5 * 9.81)
    sensor_repeatability_fraction: float = 0.01 / (3.5 * 9.81)
    platform_min_side_fraction: float = 0.1


def _round(value: float, digits: int = 3) -> float:
    """value to `digits` significant digits: a default, not a measurement."""
    if value == 0:
        return 0.0
    return float(f"{value:.{digits}g}")


def initial_cable_lengths(model: CasprModel) -> np.ndarray:
    """|A_i B_i| at q_initial, as CASPR computes them (r_OB = p + R p_PB)."""
    p_WB = model.initial_xyz + (model.R_WP_initial @ _anchors(model).T).T
    return np.linalg.norm(p_WB - _exits(model), axis=1)


def _exits(model: CasprModel) -> np.ndarray:
    return np.array([c.p_WA for c in model.cables])


def _anchors(model: CasprModel) -> np.ndarray:
    return np.array([c.p_PB for c in model.cables])


def _one_or_each(values) -> list[float]:
    values = [float(v) for v in values]
    return values[:1] if all(v == values[0] for v in values) else values


def robot_fields(model: CasprModel, defaults: CasprDefaults | None = None) -> dict:
    """The fields of a robot file (RobotConfig) for a CASPR model: geometry,
    inertia and initial pose as written, the rest from `defaults`."""
    d = defaults or CasprDefaults()
    p_WA, p_PB = _exits(model), _anchors(model)
    lengths = initial_cable_lengths(model)
    if np.any(lengths <= 0):
        raise ConfigError(
            f"robot: {model.name}: cable {int(np.argmin(lengths)) + 1} has zero "
            "length at q_initial"
        )
    max_tension = min(c.force_max_N for c in model.cables)
    # Mean translational stiffness (1/3) Σ EA/l_i = m ω_c², but no more than
    # max_strain at the rated force.
    EA_mode = 3 * model.mass_kg * d.cable_mode_rad_per_s**2 / np.sum(1 / lengths)
    EA_ideal = _round(max(EA_mode, max_tension / d.max_strain))
    EA = [c.K_N if c.K_N is not None else EA_ideal for c in model.cables]
    damping = [
        _round(ea / l * d.damping_time_s) for ea, l in zip(EA, lengths, strict=True)
    ]
    weight = model.mass_kg * GRAVITY_M_PER_S2
    frame = float(np.max(np.ptp(p_WA, axis=0)))
    scale = frame / d.reference_frame_size_m
    box = np.ptp(p_PB, axis=0)
    box = np.maximum(box, d.platform_min_side_fraction * max(box.max(), 1e-3))
    fields = dict(
        name=model.name
        if model.cable_set == model.default_cable_set
        else f"{model.name}-{model.cable_set}",
        exit_points_W=p_WA.tolist(),
        anchor_points_P=p_PB.tolist(),
        mass_kg=model.mass_kg,
        com_P=model.com_P.tolist(),
        inertia_P_about_com=model.I_Scm_P.tolist(),
        cable_EA_N=_one_or_each(EA),
        cable_damping_Ns_per_m=_one_or_each(damping),
        max_tension_N=max_tension,
        platform_size_m=[_round(s) for s in box],
        winch=dict(
            max_velocity_m_per_s=_round(d.reference_max_velocity_m_per_s * scale),
            max_acceleration_m_per_s2=_round(
                d.reference_max_acceleration_m_per_s2 * scale
            ),
            time_constant_s=d.winch_time_constant_s,
        ),
        tension_sensor=dict(
            min_N=_round(d.sensor_min_fraction * max_tension),
            max_N=max_tension,
            accuracy_N=_round(d.sensor_accuracy_fraction * weight),
            repeatability_N=_round(d.sensor_repeatability_fraction * weight),
        ),
        initial_pose=dict(
            xyz=model.initial_xyz.tolist(), rxyz_deg=model.initial_rxyz_deg.tolist()
        ),
    )
    fields.update(pulley_fields(model))
    return fields


def pulley_fields(model: CasprModel) -> dict:
    """The robot's per-cable pulley fields of a model's base_rotating_pulley
    (none if it has none): radius 0 and an upward axis on a cable without
    one, whose fixed point stays its base attachment."""
    if not any(c.pulley is not None for c in model.cables):
        return {}
    pulleys = [c.pulley for c in model.cables]
    up = [0.0, 0.0, 1.0]
    return dict(
        pulley_radius_m=[0.0 if p is None else p.radius_m for p in pulleys],
        pulley_axis_W=[up if p is None else p.entry_vector_W.tolist() for p in pulleys],
        pulley_fixed_point_W=[c.p_WA.tolist() for c in model.cables],
    )


def yaml_header(model: CasprModel) -> str:
    """The comment block of an imported robot file: where it came from, and
    what was read how."""
    force_min = _one_or_each(c.force_min_N for c in model.cables)
    force_max = _one_or_each(c.force_max_N for c in model.cables)
    kinds = ", ".join(sorted({c.kind for c in model.cables}))
    text = (
        f"{model.name}, imported from CASPR's {model.bodies_file.name} and "
        f"{model.cables_file.name}, cable set {model.cable_set!r} (of "
        f"{list(model.cable_sets)}). World W: CASPR's frame 0, unchanged. "
        "Platform P: the joint frame; initial_pose is q_initial, whose "
        "rotation is Rx(a) Ry(b) Rz(c) (rxyz_deg here, in degrees). "
        f"Cables: {kinds}; force_min {force_min} N, force_max {force_max} N "
        "(max_tension_N is the smallest force_max). EA of ideal cables, "
        "damping, winch, tension sensors and platform_size_m are defaults "
        "scaled to the robot (cdpr_drake/model/caspr.py says how): edit them "
        "here."
    )
    if any(c.pulley is not None for c in model.cables):
        text += (
            " pulley_*: the base_rotating_pulley as written (the plant "
            "simulates them; the controller's model has point pulleys at "
            "their fixed_location)."
        )
    return "".join(f"# {line}\n" for line in textwrap.wrap(text, 76))


_warned: set[str] = set()


def load_caspr_fields(spec: str) -> dict:
    """The robot fields of `caspr:PATH[#ID]`: read, converted, and each
    warning printed once per process to stderr, one line each."""
    path, cable_set = parse_spec(spec)
    model = read_caspr(path, cable_set)
    for line in model.warnings():
        if line not in _warned:
            _warned.add(line)
            print(f"cdpr-drake: warning: {line}", file=sys.stderr)
    return robot_fields(model)

"""URDF of the gantry for viewers (`robot_description`), generated from the configuration (ROS-free).

Links are the frames of sim_node.frames, with simple shapes of the configured dimensions and masses at the
machine's rest pose (all joints 0, the TCP at the origin of `machine`, DESIGN §2):
    machine      the base: the work table (top 10 mm below the focal plane z = 0) and the two X guide rails
                 at y = ±span/2 under the bridge
    bridge       box 0.2 m × span × 0.2 m at the bridge height (ram length + focal distance), mass m_B
    bridge_bend  the bending-mode deflection at the Y slide (no shape of its own: the slides hang from it)
    y_slide      box 0.4 m³, its mass; z_slide: box width² × ram length below the carriage, its mass
    head         the scanner optics (cylinder) at the ram's end, the beam down to the focal point `tcp`
Joints `x`, `y`, `z` are prismatic along the machine axes within the travel (the names of /joint_states);
`bridge_bend` and `head` are `fixed` when static in the model, else `floating` (their pose comes from /tf,
as every transform does: sim_node publishes the MuJoCo poses, compliance included, not this kinematics).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from hybridpos.config import MachineConfig
from sim_node.frames import FRAMES

BRIDGE_WIDTH_M = 0.2  # square section of the bridge beam (sim_node.mjcf's inertia box)
Y_SLIDE_SIZE_M = 0.4
RAIL_SECTION_M = 0.1
TABLE_THICKNESS_M = 0.02
HEAD_RADIUS_M, HEAD_LENGTH_M = 0.06, 0.1
BEAM_RADIUS_M, TCP_RADIUS_M = 0.002, 0.005
MATERIALS = {"frame": "0.55 0.57 0.6 1", "slide": "0.2 0.4 0.7 1", "table": "0.35 0.35 0.35 1",
             "optics": "0.1 0.1 0.1 1", "beam": "0.9 0.1 0.1 0.8"}


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _visual(shape: str, xyz: tuple[float, float, float], material: str) -> str:
    return f'<visual><origin xyz="{_f(*xyz)}"/><geometry>{shape}</geometry><material name="{material}"/></visual>'


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float], material: str) -> str:
    return _visual(f'<box size="{_f(*size)}"/>', xyz, material)


def _inertial(mass_kg: float, size: tuple[float, float, float], xyz: tuple[float, float, float]) -> str:
    a, b, c = size
    ixx, iyy, izz = mass_kg * (b * b + c * c) / 12, mass_kg * (a * a + c * c) / 12, mass_kg * (a * a + b * b) / 12
    return (f'<inertial><origin xyz="{_f(*xyz)}"/><mass value="{_f(mass_kg)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>')


def build_urdf(config: MachineConfig, static: dict[str, bool]) -> str:
    """The URDF text of the simulated machine; `static[frame]` as sim_node.frames.MachineFrames finds it."""
    plant, travel = config.actual_plant(), config.travel
    zs, span = plant.z_slide, plant.bridge.span_m
    height = zs.length_m + zs.focal_distance_m
    speed = max(config.path_limits.max_feed_m_s, config.path_limits.rapid_velocity_m_s)
    x_low, x_high = travel.x_m
    rail_length = x_high - x_low + 2 * BRIDGE_WIDTH_M
    x_mid = 0.5 * (x_low + x_high)
    table = (x_high - x_low, travel.y_m[1] - travel.y_m[0], TABLE_THICKNESS_M)
    links = {
        FRAMES[0].parent: "".join([
            _box(table, (x_mid, 0.5 * sum(travel.y_m), -0.01 - TABLE_THICKNESS_M / 2), "table"),
            *(_box((rail_length, RAIL_SECTION_M, RAIL_SECTION_M),
                   (x_mid, side * span / 2, height - (BRIDGE_WIDTH_M + RAIL_SECTION_M) / 2), "frame")
              for side in (-1, 1))]),
        "bridge": _box((BRIDGE_WIDTH_M, span, BRIDGE_WIDTH_M), (0, 0, 0), "frame")
        + _inertial(plant.bridge.mass_kg, (BRIDGE_WIDTH_M, span, BRIDGE_WIDTH_M), (0, 0, 0)),
        "bridge_bend": "",
        "y_slide": _box((Y_SLIDE_SIZE_M,) * 3, (0, 0, 0), "slide")
        + _inertial(plant.y_slide.mass_kg, (Y_SLIDE_SIZE_M,) * 3, (0, 0, 0)),
        "z_slide": _box((zs.width_m, zs.width_m, zs.length_m), (0, 0, -zs.length_m / 2), "slide")
        + _inertial(zs.mass_kg, (zs.width_m, zs.width_m, zs.length_m), (0, 0, -zs.length_m / 2)),
        "head": _visual(f'<cylinder radius="{_f(HEAD_RADIUS_M)}" length="{_f(HEAD_LENGTH_M)}"/>',
                        (0, 0, HEAD_LENGTH_M / 2), "optics")
        + _visual(f'<cylinder radius="{_f(BEAM_RADIUS_M)}" length="{_f(zs.focal_distance_m)}"/>',
                  (0, 0, -zs.focal_distance_m / 2), "beam"),
        "tcp": _visual(f'<sphere radius="{_f(TCP_RADIUS_M)}"/>', (0, 0, 0), "beam"),
    }

    forces = [d.motor_constant_n_a * d.current_limit_a for d in plant.drives.axes()]

    def prismatic(axis: str, low_high: tuple[float, float], force_n: float) -> tuple[str, str]:
        return "prismatic", (f'<axis xyz="{axis}"/><limit lower="{_f(low_high[0])}" upper="{_f(low_high[1])}" '
                             f'effort="{_f(force_n)}" velocity="{_f(speed)}"/>')

    def resting(name: str) -> tuple[str, str]:
        return ("fixed" if static[name] else "floating"), ""

    joints = {  # link: (its joint's name, (type, limits), origin at rest)
        "bridge": ("x", prismatic("1 0 0", travel.x_m, forces[0]), (0, 0, height)),
        "bridge_bend": ("bridge_bend", resting("bridge_bend"), (0, 0, 0)),
        "y_slide": ("y", prismatic("0 1 0", travel.y_m, forces[1]), (0, 0, 0)),
        "z_slide": ("z", prismatic("0 0 1", travel.z_m, forces[2]), (0, 0, 0)),
        "head": ("head", resting("head"), (0, 0, -zs.length_m)),
        "tcp": ("focal_point", ("fixed", ""), (0, 0, -zs.focal_distance_m)),
    }
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr("hybridpos_gantry")}>']
    parts += [f'  <material name="{name}"><color rgba="{rgba}"/></material>' for name, rgba in MATERIALS.items()]
    parts += [f'  <link name="{name}">{body}</link>' for name, body in links.items()]
    for frame in FRAMES:
        joint, (kind, limits), origin = joints[frame.name]
        parts.append(f'  <joint name="{joint}" type="{kind}"><parent link="{frame.parent}"/>'
                     f'<child link="{frame.name}"/><origin xyz="{_f(*origin)}" rpy="0 0 0"/>{limits}</joint>')
    return "\n".join(parts) + "\n</robot>\n"

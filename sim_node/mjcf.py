"""MJCF of the reference gantry, generated from the configuration (never a hand-kept copy).

Kinematic tree (seed §2.2, Figs. 2–4), slide joints unless noted; `k` marks a spring-damper joint:
    world ─ gantry  [x drive, gy k, gz k]             main bridge body, m1 = m_B − m_x(a)
            └ bend_x [bx k: c_x(a) = c0x/Q(a)]         x-mode body, m_x(a) − m_z(a)
              └ bend_z [bz k: c_z(a) = c0z/Q(a)]       z-mode body m_z(a), the Y slide's base
                └ y_slide [y drive, yx k, yz k]
                  └ z_slide [z drive, zx k, zy k]      condensed ram, or the top of three thirds joined by
                    (└ z_mid └ z_bot [hinges about x and y, c_φ])      rotational springs (verification)
                       sites `head` (accelerometer) at the ram's end, `tcp` (focal point) below it
With `structure: rigid` the spring joints are left out (bodies welded). Gravity acts on the accelerometer;
the static sag is taken out by gravity compensation on every body (the CNC's sag table and the Z
counterbalance), which leaves the linear dynamics unchanged. The TCP is at the origin when all joints are 0.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hybridpos.config import Guide, PlantConfig
from hybridpos.contract import GRAVITY_M_S2

DRIVE_JOINTS: tuple[str, str, str] = ("x", "y", "z")
BENDING_BODIES: tuple[str, str, str] = ("gantry", "bend_x", "bend_z")
BENDING_JOINTS: tuple[str, str] = ("bx", "bz")


def _spring(name: str, axis: str, g: Guide, flexible: bool) -> str:
    if not flexible:
        return ""
    return (
        f'<joint name="{name}" type="slide" axis="{axis}" stiffness="{g.stiffness_n_m!r}" '
        f'damping="{g.damping_n_s_m!r}"/>'
    )


def _drive(name: str, axis: str, plant: PlantConfig, dt: float) -> str:
    f = getattr(plant.friction, name)
    return (
        f'<joint name="{name}" type="slide" axis="{axis}" frictionloss="{f.static_n!r}" '
        f'damping="{f.viscous_n_s_m!r}" solreffriction="{2 * dt!r} 1"/>'
    )


def _box_inertia(m: float, a: float, b: float, c: float) -> str:
    return f"{m * (b * b + c * c) / 12!r} {m * (a * a + c * c) / 12!r} {m * (a * a + b * b) / 12!r}"


def _ram(plant: PlantConfig) -> str:
    zs = plant.z_slide
    length, w, f = zs.length_m, zs.width_m, zs.focal_distance_m
    flex = plant.structure == "flexible"
    joints = (
        "{z_drive}"
        + _spring("zx", "1 0 0", plant.guides.z_slide_x, flex)
        + _spring("zy", "0 1 0", plant.guides.z_slide_y, flex)
    )
    if plant.z_slide_model == "condensed":
        return (
            f'<body gravcomp="1" name="z_slide">{joints}'
            f'<inertial pos="0 0 {-length / 2!r}" mass="{zs.mass_kg!r}" diaginertia="{_box_inertia(zs.mass_kg, w, w, length)}"/>'
            f'<site name="head" pos="0 0 {-length!r}"/><site name="tcp" pos="0 0 {-length - f!r}"/></body>'
        )
    third, m3 = length / 3.0, zs.mass_kg / 3.0
    inertial = (
        f'<inertial pos="0 0 {-third / 2!r}" mass="{m3!r}" diaginertia="{_box_inertia(m3, w, w, third)}"/>'
    )
    hinges = "".join(
        f'<joint name="{{name}}_{ax}" type="hinge" axis="{axis}" stiffness="{zs.joint_stiffness_n_m_rad!r}" '
        f'damping="{zs.joint_damping_n_m_s_rad!r}"/>'
        for ax, axis in (("rx", "1 0 0"), ("ry", "0 1 0"))
    )
    bottom = f'<site name="head" pos="0 0 {-third!r}"/><site name="tcp" pos="0 0 {-third - f!r}"/>'
    return (
        f'<body gravcomp="1" name="z_slide">{joints}{inertial}'
        f'<body gravcomp="1" name="z_mid" pos="0 0 {-third!r}">{hinges.format(name="z_mid")}{inertial}'
        f'<body gravcomp="1" name="z_bot" pos="0 0 {-third!r}">{hinges.format(name="z_bot")}{inertial}{bottom}'
        "</body></body></body>"
    )


def build_mjcf(plant: PlantConfig, physics_period_s: float) -> str:
    """The MJCF text of the gantry at the bridge centre (Q = 1); `GantryModel` moves the modes with y."""
    dt = physics_period_s
    flex = plant.structure == "flexible"
    b, g = plant.bridge, plant.guides
    mx, mz = b.horizontal.modal_mass_kg, b.vertical.modal_mass_kg
    height = plant.z_slide.length_m + plant.z_slide.focal_distance_m
    w = 0.2
    bend_x = (
        (
            f'<joint name="bx" type="slide" axis="1 0 0" stiffness="{b.horizontal.stiffness_n_m!r}" '
            f'damping="{b.horizontal.damping_n_s_m!r}"/>'
        )
        if flex
        else ""
    )
    bend_z = (
        (
            f'<joint name="bz" type="slide" axis="0 0 1" stiffness="{b.vertical.stiffness_n_m!r}" '
            f'damping="{b.vertical.damping_n_s_m!r}"/>'
        )
        if flex
        else ""
    )
    my = plant.y_slide.mass_kg
    ram = _ram(plant).replace("{z_drive}", _drive("z", "0 0 1", plant, dt))
    drives = "".join(
        f'<motor name="{n}" joint="{n}" gear="{d.motor_constant_n_a!r}" ctrllimited="true" '
        f'ctrlrange="{-d.current_limit_a!r} {d.current_limit_a!r}"/>'
        for n, d in zip(DRIVE_JOINTS, plant.drives.axes())
    )
    return f"""<mujoco model="hybridpos_reference_gantry">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{dt!r}" gravity="0 0 {-GRAVITY_M_S2!r}" integrator="implicitfast"/>
  <worldbody>
    <body gravcomp="1" name="gantry" pos="0 0 {height!r}">
      {_drive("x", "1 0 0", plant, dt)}{_spring("gy", "0 1 0", g.gantry_y, flex)}{_spring("gz", "0 0 1", g.gantry_z, flex)}
      <inertial pos="0 0 0" mass="{b.mass_kg - mx!r}" diaginertia="{_box_inertia(b.mass_kg - mx, w, b.span_m, w)}"/>
      <body gravcomp="1" name="bend_x">{bend_x}
        <inertial pos="0 0 0" mass="{mx - mz!r}" diaginertia="1 1 1"/>
        <body gravcomp="1" name="bend_z">{bend_z}
          <inertial pos="0 0 0" mass="{mz!r}" diaginertia="1 1 1"/>
          <body gravcomp="1" name="y_slide">
            {_drive("y", "0 1 0", plant, dt)}{_spring("yx", "1 0 0", g.y_slide_x, flex)}{_spring("yz", "0 0 1", g.y_slide_z, flex)}
            <inertial pos="0 0 0" mass="{my!r}" diaginertia="{_box_inertia(my, 0.4, 0.4, 0.4)}"/>
            {ram}
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>{drives}</actuator>
  <sensor><accelerometer name="head_acc" site="head"/></sensor>
</mujoco>"""


class GantryModel:
    """The compiled MuJoCo model and data, with the bridge modes set for the Y slide position.

    `set_bridge_position(y)` applies Eqs. (2)–(3): c(a) = c0/Q(a), m(a) = m0/Q(a) on the bending bodies and
    joints (body masses and joint stiffness changed in the compiled model; the damping stays constant).
    """

    def __init__(self, plant: PlantConfig, physics_period_s: float) -> None:
        self.plant = plant
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(plant, physics_period_s))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.drive_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in DRIVE_JOINTS])
        self.drive_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in DRIVE_JOINTS])
        self.tcp_site = m.site("tcp").id
        self.head_site = m.site("head").id
        self._bodies = np.array([m.body(n).id for n in BENDING_BODIES])
        self.flexible = plant.structure == "flexible"
        self._joints = (
            np.array([m.joint(n).id for n in BENDING_JOINTS]) if self.flexible else np.zeros(0, int)
        )
        self.q = float("nan")
        self._parameters = [n for n in dir(m) if not n.startswith("_")
                            and isinstance(getattr(m, n), np.ndarray) and getattr(m, n).dtype == np.float64]
        self.set_bridge_position(0.0)

    def set_plant(self, plant: PlantConfig) -> None:
        """Take the numbers of another plant configuration of the same structure (a `plant_drift` value): every
        compiled parameter of its MJCF (masses, inertias, stiffness, damping, friction loss, positions, and the
        constants MuJoCo derives from them), then the bridge modes for the present Y position. The state
        (data) is untouched."""
        fresh = mujoco.MjModel.from_xml_string(build_mjcf(plant, float(self.model.opt.timestep)))
        for name in self._parameters:
            getattr(self.model, name)[...] = getattr(fresh, name)
        self.plant = plant
        self.q = float("nan")
        self.set_bridge_position(float(self.data.qpos[self.drive_qpos[1]]))

    def bending(self, q: float) -> tuple[np.ndarray, np.ndarray]:
        """Masses of (gantry, bend_x, bend_z) and stiffness of (bx, bz) at bending factor Q = q."""
        b = self.plant.bridge
        mx, mz = b.horizontal.modal_mass_kg / q, b.vertical.modal_mass_kg / q
        masses = np.array([b.mass_kg - mx, mx - mz, mz])
        return masses, np.array([b.horizontal.stiffness_n_m / q, b.vertical.stiffness_n_m / q])

    def set_bridge_position(self, y_m: float) -> float:
        """Set Q(a) for Y slide position y (no-op when Q is unchanged); returns Q."""
        q = self.plant.bridge.q(y_m)
        if q != self.q:
            self.q = q
            masses, stiffness = self.bending(q)
            self.model.body_mass[self._bodies] = masses
            if self.flexible:
                self.model.jnt_stiffness[self._joints] = stiffness
        return q

"""The machine's frames for viewers (/tf, /tf_static, /joint_states), read off the MuJoCo state (ROS-free).

Each frame is the pose of a MuJoCo body or site (sim_node.mjcf) relative to its parent frame; the root is the
contract's frame `machine` (DESIGN §2), MuJoCo's world:
    machine ─ bridge            body gantry: X drive, gantry guides (c_gy, c_gz)
              └ bridge_bend     body bend_z: the bridge's bending-mode deflection at the Y slide (both modes)
                └ y_slide       body y_slide: Y drive, its guides (c_yx, c_yz)
                  └ z_slide     body z_slide: Z drive, its guides (c_zx, c_zy)
                    └ head      site head: the scanner head, where the accelerometer sits
                      └ tcp     site tcp: the focal point (tcp_true)
A frame is static when no joint lies between its body and its parent's (`head` and `tcp` on the condensed
ram, `bridge_bend` on a rigid structure): it goes to /tf_static once, the others to /tf at every view cycle.
Relative pose of child c in parent p: t = R_pᵀ (x_c − x_p), q = q_p* ⊗ q_c (a site's world quaternion is its
body's ⊗ the site's own); quaternions are returned as (x, y, z, w), the order of geometry_msgs/Quaternion.
The drive joints' positions and velocities are the carriage states of /joint_states (ground truth: the
linear scales read them with their noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hybridpos.contract import FRAME_ID
from sim_node.mjcf import GantryModel


@dataclass(frozen=True)
class Frame:
    name: str
    parent: str
    kind: str  # "body" or "site" of the MJCF
    mujoco_name: str


FRAMES: tuple[Frame, ...] = (
    Frame("bridge", FRAME_ID, "body", "gantry"),
    Frame("bridge_bend", "bridge", "body", "bend_z"),
    Frame("y_slide", "bridge_bend", "body", "y_slide"),
    Frame("z_slide", "y_slide", "body", "z_slide"),
    Frame("head", "z_slide", "site", "head"),
    Frame("tcp", "head", "site", "tcp"),
)
FRAME_NAMES: tuple[str, ...] = tuple(f.name for f in FRAMES)
FRAME_PARENTS: tuple[str, ...] = tuple(f.parent for f in FRAMES)


@dataclass(frozen=True)
class FrameSample:
    """The frames at one instant: parent-relative translations (F, 3) in m and rotations (F, 4) as x, y, z, w;
    the drive joints' positions (3,) in m and velocities (3,) in m/s."""

    translations_m: np.ndarray
    rotations_xyzw: np.ndarray
    joint_position_m: np.ndarray
    joint_velocity_m_s: np.ndarray


def _qmul(p: list[float], q: list[float]) -> list[float]:
    """Hamilton product p ⊗ q of quaternions (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return [pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw]


class MachineFrames:
    """Reads FRAMES off a GantryModel's MuJoCo data (after mj_kinematics, as Plant leaves it).

    Six frames: plain float arithmetic (measured ≈ 5x faster than numpy on arrays this small)."""

    def __init__(self, gantry: GantryModel) -> None:
        m = gantry.model
        self._gantry = gantry
        index = {FRAME_ID: -1, **{f.name: i for i, f in enumerate(FRAMES)}}  # −1: the root (world)
        self._parent = [index[f.parent] for f in FRAMES]
        self._refs = [(m.body(f.mujoco_name).id, -1) if f.kind == "body"
                      else (int(m.site_bodyid[m.site(f.mujoco_name).id]), m.site(f.mujoco_name).id) for f in FRAMES]
        self._site_quat = {site: m.site_quat[site].tolist() for _, site in self._refs if site >= 0}
        bodies = [body for body, _ in self._refs]
        self.static: tuple[bool, ...] = tuple(_rigidly_attached(m, bodies[i], 0 if p < 0 else bodies[p])
                                              for i, p in enumerate(self._parent))

    def transforms(self, sample: FrameSample, static: bool,
                   ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray]:
        """(parents, children, translations, rotations) of the static (or the moving) frames of `sample`."""
        kept = [i for i, s in enumerate(self.static) if s == static]
        return (tuple(FRAME_PARENTS[i] for i in kept), tuple(FRAME_NAMES[i] for i in kept),
                sample.translations_m[kept], sample.rotations_xyzw[kept])

    def sample(self) -> FrameSample:
        d = self._gantry.data
        xpos, xmat, xquat = d.xpos.tolist(), d.xmat.tolist(), d.xquat.tolist()
        spos, smat = d.site_xpos.tolist(), d.site_xmat.tolist()
        world = []  # (position, row-major rotation matrix, quaternion w, x, y, z) of each frame
        for body, site in self._refs:
            if site >= 0:
                world.append((spos[site], smat[site], _qmul(xquat[body], self._site_quat[site])))
            else:
                world.append((xpos[body], xmat[body], xquat[body]))
        root = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0])
        translations, rotations = [], []
        for (x, _, q), p in zip(world, self._parent):
            xp, r, qp = root if p < 0 else world[p]
            dx, dy, dz = x[0] - xp[0], x[1] - xp[1], x[2] - xp[2]
            translations.append([r[0] * dx + r[3] * dy + r[6] * dz, r[1] * dx + r[4] * dy + r[7] * dz,
                                 r[2] * dx + r[5] * dy + r[8] * dz])  # R_pᵀ (x_c − x_p)
            w, qx, qy, qz = _qmul([qp[0], -qp[1], -qp[2], -qp[3]], q)  # q_p* ⊗ q_c
            rotations.append([qx, qy, qz, w])
        g = self._gantry
        return FrameSample(np.array(translations), np.array(rotations), d.qpos[g.drive_qpos].copy(),
                           d.qvel[g.drive_dof].copy())


def _rigidly_attached(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """No joint on the bodies from `body` up to (not including) its ancestor `ancestor`."""
    while body != ancestor:
        if model.body_jntnum[body]:
            return False
        body = int(model.body_parentid[body])
    return True

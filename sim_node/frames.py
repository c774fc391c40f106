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
Relative pose of child c in parent p: t = R_pᵀ (x_c − x_p), q = q_p* ⊗ q_c; quaternions are returned as
(x, y, z, w), the order of geometry_msgs/Quaternion. The drive joints' positions and velocities are the
carriage states of /joint_states (ground truth: the linear scales read them with their noise).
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


class MachineFrames:
    """Reads FRAMES off a GantryModel's MuJoCo data (after mj_kinematics, as Plant leaves it)."""

    def __init__(self, gantry: GantryModel) -> None:
        m = gantry.model
        self._gantry = gantry
        self._refs = [(0, -1)] + [(m.body(f.mujoco_name).id, -1) if f.kind == "body"
                                  else (int(m.site_bodyid[m.site(f.mujoco_name).id]), m.site(f.mujoco_name).id)
                                  for f in FRAMES]  # (body, site or −1) of the root and of each frame
        index = {FRAME_ID: 0, **{f.name: i + 1 for i, f in enumerate(FRAMES)}}
        self._parent = [index[f.parent] for f in FRAMES]
        self.static: tuple[bool, ...] = tuple(
            _rigidly_attached(m, self._refs[i + 1][0], self._refs[self._parent[i]][0]) for i in range(len(FRAMES)))

    def _world_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (F+1, 3) and rotation matrices (F+1, 3, 3) of the root and every frame in the world."""
        d = self._gantry.data
        pos, rot = np.zeros((len(self._refs), 3)), np.tile(np.eye(3), (len(self._refs), 1, 1))
        for i, (body, site) in enumerate(self._refs[1:], start=1):
            if site >= 0:
                pos[i], rot[i] = d.site_xpos[site], d.site_xmat[site].reshape(3, 3)
            else:
                pos[i], rot[i] = d.xpos[body], d.xmat[body].reshape(3, 3)
        return pos, rot

    def transforms(self, sample: FrameSample, static: bool,
                   ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray]:
        """(parents, children, translations, rotations) of the static (or the moving) frames of `sample`."""
        kept = [i for i, s in enumerate(self.static) if s == static]
        return (tuple(FRAME_PARENTS[i] for i in kept), tuple(FRAME_NAMES[i] for i in kept),
                sample.translations_m[kept], sample.rotations_xyzw[kept])

    def sample(self) -> FrameSample:
        pos, rot = self._world_poses()
        translations, rotations = np.empty((len(FRAMES), 3)), np.empty((len(FRAMES), 4))
        quat = np.empty(4)
        for i, p in enumerate(self._parent):
            translations[i] = rot[p].T @ (pos[i + 1] - pos[p])
            mujoco.mju_mat2Quat(quat, (rot[p].T @ rot[i + 1]).reshape(-1))  # w, x, y, z
            rotations[i] = quat[[1, 2, 3, 0]]
        g = self._gantry
        return FrameSample(translations, rotations, g.data.qpos[g.drive_qpos].copy(), g.data.qvel[g.drive_dof].copy())


def _rigidly_attached(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """No joint on the bodies from `body` up to (not including) its ancestor `ancestor`."""
    while body != ancestor:
        if model.body_jntnum[body]:
            return False
        body = int(model.body_parentid[body])
    return True

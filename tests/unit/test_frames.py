"""The machine's frames (sim_node.frames) and its URDF (sim_node.urdf): the TF tree is the MuJoCo state."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hybridpos import contract
from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from sim_node.frames import FRAME_NAMES, FRAME_PARENTS, FrameSample, MachineFrames
from sim_node.plant import Plant
from sim_node.urdf import build_urdf


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


def world_positions(sample: FrameSample) -> dict[str, np.ndarray]:
    """Each frame's origin in `machine`, composing the parent-relative transforms down the chain."""
    from scipy.spatial.transform import Rotation

    pose = {contract.FRAME_ID: (np.zeros(3), Rotation.identity())}
    for name, parent, t, q in zip(FRAME_NAMES, FRAME_PARENTS, sample.translations_m, sample.rotations_xyzw):
        p, r = pose[parent]
        pose[name] = (p + r.apply(t), r * Rotation.from_quat(q))
    return {name: p for name, (p, _) in pose.items()}


def accelerate_x(plant: Plant, cycles: int, a_m_s2: float = 3.0) -> None:
    """Command x(t) = a t²/2 for `cycles` control periods (the bridge's first mode rings)."""
    T = plant.config.timing.control_period_s
    for k in range(cycles):
        t0, t1 = k * T, (k + 1) * T
        start, end = (Pva(np.array([a_m_s2 * t * t / 2, 0, 0]), np.array([a_m_s2 * t, 0, 0]), np.array([a_m_s2, 0, 0]))
                      for t in (t0, t1))
        plant.step(PvaSegment(round(t0 * 1e9), T, start, end))


def test_at_rest_the_tcp_frame_is_the_origin_and_only_the_ram_sites_are_static(config) -> None:  # type: ignore[no-untyped-def]
    frames = MachineFrames(Plant(config).gantry)
    world = world_positions(frames.sample())
    np.testing.assert_allclose(world["tcp"], 0.0, atol=1e-12)
    height = config.plant.z_slide.length_m + config.plant.z_slide.focal_distance_m
    np.testing.assert_allclose(world["bridge"], [0, 0, height], atol=1e-12)
    assert dict(zip(FRAME_NAMES, frames.static)) == {"bridge": False, "bridge_bend": False, "y_slide": False,
                                                      "z_slide": False, "head": True, "tcp": True}


THREE_BODY = {"plant": {"z_slide_model": "three_body"}, "timing": {"physics_period_s": 1e-6}}  # 5e9 N·m/rad


@pytest.mark.parametrize(("overrides", "static"), [({"plant": {"structure": "rigid"}}, {"bridge_bend", "head", "tcp"}),
                                                   (THREE_BODY, {"tcp"})])
def test_static_frames_follow_the_model(overrides: dict, static: set[str]) -> None:
    frames = MachineFrames(Plant(load_config(overrides=overrides)).gantry)
    assert {n for n, s in zip(FRAME_NAMES, frames.static) if s} == static


@pytest.mark.parametrize(("overrides", "cycles"), [({}, 60), (THREE_BODY, 20)])  # three bodies: 1000 steps a cycle
def test_the_bridge_frame_shows_the_bending_mode_and_the_chain_ends_at_tcp_true(overrides: dict, cycles: int) -> None:
    plant = Plant(load_config(overrides=overrides))
    frames = MachineFrames(plant.gantry)
    accelerate_x(plant, cycles)
    sample = frames.sample()
    m, d = plant.model, plant.data
    bend = sample.translations_m[FRAME_NAMES.index("bridge_bend")]
    bx, bz = (d.qpos[m.jnt_qposadr[m.joint(name).id]] for name in ("bx", "bz"))
    np.testing.assert_allclose(bend, [bx, 0.0, bz], rtol=0, atol=1e-15)
    assert abs(bx) > 1e-7  # the accelerated bridge lags at the slide (the first horizontal mode)
    np.testing.assert_allclose(world_positions(sample)["tcp"], d.site_xpos[plant.gantry.tcp_site], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sample.rotations_xyzw, axis=1), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sample.joint_position_m, d.qpos[plant.gantry.drive_qpos])
    np.testing.assert_array_equal(sample.joint_velocity_m_s, d.qvel[plant.gantry.drive_dof])
    assert sample.joint_velocity_m_s[0] == pytest.approx(3.0 * cycles * 1e-3, rel=0.1)  # it follows the ramp


def test_the_urdf_has_a_link_per_frame_and_the_configured_joints_and_masses(config) -> None:  # type: ignore[no-untyped-def]
    frames = MachineFrames(Plant(config).gantry)
    robot = ET.fromstring(build_urdf(config, dict(zip(FRAME_NAMES, frames.static))))
    assert [link.get("name") for link in robot.iter("link")] == [contract.FRAME_ID, *FRAME_NAMES]
    joints = {j.get("name"): j for j in robot.iter("joint")}
    assert [(j.find("parent").get("link"), j.find("child").get("link")) for j in joints.values()] == list(
        zip(FRAME_PARENTS, FRAME_NAMES))
    for axis, bounds in zip(contract.AXES, config.travel.bounds()):
        limit = joints[axis].find("limit")
        assert joints[axis].get("type") == "prismatic"
        assert (float(limit.get("lower")), float(limit.get("upper"))) == bounds
    assert {n: j.get("type") for n, j in joints.items() if n not in contract.AXES} == {
        "bridge_bend": "floating", "head": "fixed", "focal_point": "fixed"}
    masses = {link.get("name"): float(link.find("inertial/mass").get("value"))
              for link in robot.iter("link") if link.find("inertial") is not None}
    plant = config.plant
    assert masses == {"bridge": plant.bridge.mass_kg, "y_slide": plant.y_slide.mass_kg,
                      "z_slide": plant.z_slide.mass_kg}
    head = joints["head"].find("origin").get("xyz").split()
    assert float(head[2]) == -plant.z_slide.length_m

"""One plant run serving every strategy that gives the axes the path (`none` and the Kalman strategies).

The plant never sees the scanner: its outputs depend only on the axis commands (and its seeded sensor noise).
`RecordingPlant` runs the real plant and keeps each cycle's command, output and MuJoCo state (what the robot
frames are sampled from); `PlaybackPlant` hands a later run the recorded outputs and states while its commands are
exactly the recorded ones, so that run's Recording is the one a live plant gives, bit for bit
(tests/unit/test_robustness_study.py), at the cost of the strategy alone. A command that differs raises
`CommandDiffers`: the caller runs that strategy on a live plant instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridpos.pva import PvaSegment
from sim_node.mjcf import GantryModel
from sim_node.plant import Plant, PlantOutput


class CommandDiffers(Exception):
    """The strategy's axis command is not the recorded one: its plant would respond differently."""


def _same(a: PvaSegment, b: PvaSegment) -> bool:
    return a.t0_ns == b.t0_ns and a.duration_s == b.duration_s and all(
        np.array_equal(x, y) for x, y in ((a.start.p, b.start.p), (a.start.v, b.start.v), (a.start.a, b.start.a),
                                          (a.end.p, b.end.p), (a.end.v, b.end.v), (a.end.a, b.end.a)))


_STATE = ("qpos", "qvel", "xpos", "xmat", "xquat", "site_xpos", "site_xmat")  # what sim_node.frames samples


@dataclass(frozen=True)
class _State:
    """A copy of the MuJoCo data fields the robot frames are sampled from."""

    qpos: np.ndarray
    qvel: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray
    xquat: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray


def _state(gantry: GantryModel) -> _State:
    return _State(*(getattr(gantry.data, name).copy() for name in _STATE))


class RecordingPlant:
    """A live plant that keeps what it was commanded, what it answered and its state after each cycle."""

    def __init__(self, plant: Plant) -> None:
        self.plant, self.gantry = plant, plant.gantry
        self.first: tuple[PlantOutput, _State] | None = None
        self.steps: list[tuple[PvaSegment, PlantOutput, _State]] = []

    def initial_output(self) -> PlantOutput:
        out = self.plant.initial_output()
        self.first = (out, _state(self.gantry))
        return out

    def step(self, command: PvaSegment) -> PlantOutput:
        out = self.plant.step(command)
        self.steps.append((command, out, _state(self.gantry)))
        return out


class _RecordedGantry:
    """Stands in for sim_node.mjcf.GantryModel where the robot frames read it: the recorded plant's model, the
    recorded state of the present cycle as `data`."""

    def __init__(self, gantry: GantryModel, state: _State) -> None:
        self.model, self.drive_qpos, self.drive_dof = gantry.model, gantry.drive_qpos, gantry.drive_dof
        self.data = state


class PlaybackPlant:
    """The recorded answers, for as long as the commands are the recorded ones."""

    def __init__(self, recorded: RecordingPlant) -> None:
        assert recorded.first is not None, "the recording plant has not run"
        self.recorded, self.k = recorded, 0
        self.gantry = _RecordedGantry(recorded.gantry, recorded.first[1])

    def initial_output(self) -> PlantOutput:
        assert self.recorded.first is not None
        return self.recorded.first[0]

    def step(self, command: PvaSegment) -> PlantOutput:
        recorded, out, state = self.recorded.steps[self.k]
        if not _same(recorded, command):
            raise CommandDiffers(f"cycle {self.k}: the axis command differs from the recorded one")
        self.k += 1
        self.gantry.data = state
        return out

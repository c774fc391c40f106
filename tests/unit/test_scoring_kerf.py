"""The scorer rebuilds the cutting geometry as the run made it: kerf-compensated with the attached
configuration's kerf table (and by the run's interpreter, from the bag metadata)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.errors import ProgramError
from hybridpos.scoring import attached_cutting_moves
from tests.unit.scoring_synth import contour_chain, recording

SQUARE = "G21 F1000\nG0 X-5 Y-5\nM3\nG41 D1\nG1 X0 Y0\nG1 X10 Y0\nG1 X10 Y10\nG1 X0 Y10\nG1 X0 Y0\nG40\nM5\nM2\n"


def test_attached_program_is_scored_against_the_compensated_path() -> None:
    config = load_config()
    rec = dataclasses.replace(recording(contour_chain()), program_text=SQUARE, program_name="square.ngc",
                              config_yaml=config.to_yaml(), metadata={"interpreter": "builtin"})
    segments, _, lines = attached_cutting_moves(rec)
    half_kerf_m = config.kerf.kerf_width_m[0] / 2
    side = next(s for s, line in zip(segments, lines) if line == 7)  # the programmed X10 edge
    np.testing.assert_allclose(side.start[0], 0.010 - half_kerf_m, atol=1e-15)
    with pytest.raises(ProgramError, match="D1: requested tool 1 not found"):  # no kerf table attached
        attached_cutting_moves(dataclasses.replace(rec, config_yaml=""))

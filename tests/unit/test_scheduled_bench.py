"""Off-centre accuracy rows of the scheduled estimator: the programs (their required figures: the slow tier of
tests/unit/test_bench_accuracy.py)."""

import math

import pytest

from hybridpos.bench.accuracy_scheduled import case_program, mismatched_bandwidth_hz
from hybridpos.config import load_config

CONFIG = load_config()


def test_case_programs_are_placed_at_the_row_y():
    mousehole = case_program("mousehole 21 m/min", -0.8, CONFIG)
    corner = case_program("r18 corner 50 m/min", 0.8, CONFIG)
    assert "G0 X-80 Y-800" in mousehole.text and "F21000" in mousehole.text
    lines = corner.text.splitlines()
    assert lines.index("G0 Y800") + 1 == lines.index("G0 X-100 Y800")  # the rapid split in two
    assert "G3 X0 Y818 I0 J18" in corner.text and "F50000" in corner.text


def test_the_mismatched_bandwidth_adds_50_us_of_lag():
    f = mismatched_bandwidth_hz(CONFIG, 50e-6)
    lag = 1 / (2 * math.pi * f) - 1 / (2 * math.pi * CONFIG.sensors.accelerometer_bandwidth_hz)
    assert lag == pytest.approx(50e-6, abs=1e-12)


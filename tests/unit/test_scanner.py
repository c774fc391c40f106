"""The ideal scanner: field clamp and the TCP sum at every fine time."""

import numpy as np

from hybridpos.config import load_config
from hybridpos.pva import Pva, PvaSegment
from scanner_node.scanner import Scanner


def test_tcp_is_structure_plus_deflection_at_every_fine_time() -> None:
    config = load_config()
    scanner = Scanner(config)
    command = PvaSegment(0, 1e-3, Pva.rest(np.array([1e-3, -2e-3, 0.0])),
                         Pva(np.array([2e-3, -1e-3, 1e-4]), np.zeros(3), np.zeros(3)))
    t_rel = -1e-4 * np.arange(9, -1, -1)
    tcp_true = np.random.default_rng(0).normal(size=(10, 3))
    out = scanner.step(command, t_rel, tcp_true)
    np.testing.assert_allclose(out.tcp_actual_m - tcp_true, command.positions(t_rel + 1e-3), atol=1e-15)
    np.testing.assert_allclose(out.state_m, command.end.p, atol=1e-15)
    assert out.saturated_time_s == 0.0


def test_deflection_is_clamped_to_the_field_and_saturation_is_timed() -> None:
    scanner = Scanner(load_config())
    command = PvaSegment.hold(0, 1e-3, np.array([0.03, -0.001, -0.01]))  # beyond ±20 mm in x, ±5 mm in z
    out = scanner.step(command, -1e-4 * np.arange(9, -1, -1), np.zeros((10, 3)))
    np.testing.assert_allclose(out.state_m, [0.02, -0.001, -0.005])
    np.testing.assert_allclose(out.tcp_actual_m[:, 0], 0.02)
    assert out.saturated_time_s == 1e-3 * 100 / 100

"""The ideal scanner: field clamp and the TCP sum at every fine time."""

import numpy as np
import pytest

from hybridpos.config import load_config
from hybridpos.diagnostics import StatusLog
from hybridpos.errors import RunFailed
from hybridpos.pva import Pva, PvaSegment, positions_from_coefficients
from scanner_node.scanner import Scanner, ScannerFault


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


def test_the_compiled_period_equals_numpys_quintic_and_clamp_bit_for_bit() -> None:
    """scanner_node.ideal_kernel against the numpy expressions it replaced, on random commands in and beyond
    the field (saturation time, onsets, peak, state at t_k and tcp_actual compared exactly)."""
    config = load_config()
    scanner, rng = Scanner(config), np.random.default_rng(7)
    limit, period = scanner.field_half_width_m, config.timing.control_period_s
    tau = period / 100 * np.arange(1, 101)
    t_rel = -1e-4 * np.arange(9, -1, -1)
    was = False
    for k in range(200):
        ends = rng.normal(size=(6, 3)) * np.array([[0.02], [2.0], [50.0], [0.02], [2.0], [50.0]])
        command = PvaSegment(k * 1_000_000, period, Pva(*ends[:3]), Pva(*ends[3:]))
        tcp_true = rng.normal(size=(10, 3))
        out = scanner.step(command, t_rel, tcp_true)
        c = command.coefficients()
        commanded = positions_from_coefficients(c, tau)
        saturated = np.any(np.abs(commanded) > limit, axis=1)
        flags = np.concatenate([[was], saturated])
        was = bool(flags[-1])
        assert out.saturated_time_s == float(np.count_nonzero(saturated)) * (period / 100)
        assert out.saturation_onsets == int(np.count_nonzero(flags[1:] & ~flags[:-1]))
        assert out.commanded_peak_m.tobytes() == np.max(np.abs(commanded), axis=0).tobytes()
        assert out.state_m.tobytes() == np.clip(commanded[-1], -limit, limit).tobytes()
        expected = tcp_true + np.clip(positions_from_coefficients(c, t_rel + period), -limit, limit)
        assert out.tcp_actual_m.tobytes() == expected.tobytes()


def _commands(k: int, scale_m: float, seed: int) -> list[PvaSegment | None]:
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.normal(scale=scale_m / 10, size=(k + 1, 3)), axis=0)
    return [None] + [PvaSegment(i * 1_000_000, 1e-3, Pva.rest(p[i]), Pva.rest(p[i + 1])) for i in range(k - 1)]


@pytest.mark.parametrize("overrides, stop_cycle, saturating", [
    ({}, 90, False), ({"scanner": {"field_half_width_m": [0.0005, 0.0005, 0.0002]}}, None, True),
    ({"scanner": {"mode": "dynamic"}}, None, False),
    ({"faults": [{"signal": "scanner", "axis": "y", "kind": "stuck", "start_s": 0.05}]}, 51, False)])
def test_run_gives_the_outputs_statuses_and_stop_of_step_and_reports_cycle_by_cycle(
        overrides: dict, stop_cycle: int | None, saturating: bool) -> None:
    """Scanner.run (the batch engine's scanner) against step + reports in a loop, as scanner_node does: the same
    states, tcp_actual, statuses and stop (a saturating run, the dynamic head, a stuck axis, a NaN command)."""
    config = load_config(overrides=overrides)
    commands = _commands(120, 0.001, 3)
    if not overrides:
        nan = commands[90]
        assert nan is not None
        commands[90] = PvaSegment(nan.t0_ns, nan.duration_s, nan.start, Pva(nan.end.p * np.nan, nan.end.v, nan.end.a))
    t_rel = -1e-4 * np.arange(9, -1, -1)
    times, trues = [t_rel] * len(commands), [np.full((10, 3), 0.001 * k) for k in range(len(commands))]
    stamps = [k * 1_000_000 for k in range(len(commands))]
    ran = Scanner(config).run(commands, times, trues, stamps, StatusLog("scanner_node", 1_000_000))
    scanner, log = Scanner(config), StatusLog("scanner_node", 1_000_000)
    states, actual, statuses, stop = [], [], [], None
    for k, (command, t, x) in enumerate(zip(commands, times, trues)):
        try:
            out = scanner.step(command, t, x)
        except ScannerFault as exc:
            statuses.append((k, exc.status(log)))
            stop = (k, str(exc))
            break
        except RunFailed as exc:
            stop = (k, str(exc))
            break
        states.append(out.state_m)
        actual.append(out.tcp_actual_m)
        statuses += [(k, d) for d in scanner.reports(out, stamps[k], log)]
    assert ran.state_m.tobytes() == np.array(states).tobytes()
    assert ran.tcp_actual_m.tobytes() == np.concatenate(actual).tobytes()
    assert ran.statuses == statuses and (ran.stop and (ran.stop[0], str(ran.stop[1]))) == stop
    assert (stop and stop[0]) == stop_cycle and any(d.message.startswith("scanner command beyond")
                                                    for _, d in statuses) == saturating

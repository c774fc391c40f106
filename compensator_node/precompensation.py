"""Pre-compensation of the dynamic scanner (ROS-free): the scanner command passed through its inverse model.

The dynamic scanner (scanner_node.scanner) realises per axis X(s) = G(s) U(s) with
    G(s) = e^(−sτ) ω² / (s² + 2ζω s + ω²),
so the command that makes it follow a wanted deflection d is U = G⁻¹ D with
    G⁻¹(s) = e^(sτ) (1 + 2ζ s/ω + s²/ω²) = 1 + c₁ s + c₂ s² + c₃ s³ + …,
    c₁ = τ + 2ζ/ω,  c₂ = τ²/2 + 2ζτ/ω + 1/ω²,  c₃ = τ³/6 + ζτ²/ω + τ/ω².
The series is applied to the two-point PVA of the wanted deflection with its jerk taken constant over the
period, j = (a₁ − a₀)/T (the command's local cubic):
    u_p = p + c₁ v + c₂ a + c₃ j,   u_v = v + c₁ a + c₂ j,   u_a = a + c₁ j   (at both ends).
This is the exact inverse on cubic motion (once the response to the start has decayed); on motion at f it
leaves a residue of order c₄ (2πf)⁴ |d|, c₄ = τ⁴/24 + ζτ³/(3ω) + τ²/(2ω²) (1e-8 of |d| at 20 Hz for the
reference galvo, against 2πf c₁ = 4 % of |d| without it).
The predicted look-ahead τ + 2ζ/ω (0.33 ms) is a third of a control period: the Taylor series needs no
future command.
"""

from __future__ import annotations

import math

import numpy as np

from compensator_node.fault_monitor import FaultEvent
from compensator_node.strategy import SensorFrame, Strategy, StrategySettings
from hybridpos.config import ScannerConfig
from hybridpos.errors import BadInputError
from hybridpos.pva import Pva, PvaSegment


class ScannerInverse:
    """u = G⁻¹ d on two-point PVA commands, with the series coefficients c₁, c₂, c₃ per axis (module doc)."""

    def __init__(self, scanner: ScannerConfig) -> None:
        if scanner.mode != "dynamic":
            raise BadInputError("scanner_precompensation inverts the dynamic scanner, but scanner.mode is "
                                f"'{scanner.mode}' (nothing to invert): set scanner.mode: dynamic in a scenario or "
                                "leave scanner_precompensation off")
        omega = 2.0 * math.pi * np.array(scanner.natural_frequency_hz)
        zeta, tau = np.array(scanner.damping_ratio), scanner.delay_s
        self.c1 = tau + 2.0 * zeta / omega
        self.c2 = tau**2 / 2.0 + 2.0 * zeta * tau / omega + 1.0 / omega**2
        self.c3 = tau**3 / 6.0 + zeta * tau**2 / omega + tau / omega**2

    def _end(self, end: Pva, jerk: np.ndarray) -> Pva:
        return Pva(end.p + self.c1 * end.v + self.c2 * end.a + self.c3 * jerk,
                   end.v + self.c1 * end.a + self.c2 * jerk,
                   end.a + self.c1 * jerk)

    def apply(self, wanted: PvaSegment) -> PvaSegment:
        """The scanner command that realises `wanted` through the dynamic scanner."""
        jerk = (wanted.end.a - wanted.start.a) / wanted.duration_s
        return PvaSegment(wanted.t0_ns, wanted.duration_s, self._end(wanted.start, jerk), self._end(wanted.end, jerk))


class Precompensated:
    """A strategy whose scanner command goes through `ScannerInverse`; its axis command is left as it is."""

    def __init__(self, inner: Strategy, inverse: ScannerInverse) -> None:
        self.inner, self.inverse = inner, inverse
        self.name = inner.name

    @property
    def status(self) -> str:
        return self.inner.status

    def take_events(self) -> list[FaultEvent]:
        return self.inner.take_events()

    def health(self) -> dict[str, float]:
        return self.inner.health()
    def retune(self, settings: StrategySettings) -> None:
        self.inner.retune(settings)

    def step(self, setpoint: PvaSegment, sensors: SensorFrame) -> tuple[PvaSegment, PvaSegment]:
        axes, scanner = self.inner.step(setpoint, sensors)
        return axes, self.inverse.apply(scanner)

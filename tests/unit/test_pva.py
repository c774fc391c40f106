"""Quintic Hermite interpolation of two-point PVA commands (DESIGN §3)."""

import numpy as np

from hybridpos.pva import Pva, PvaSegment


def _segment(rng: np.random.Generator, T: float = 1e-3) -> PvaSegment:
    a = Pva(*(rng.normal(size=3) for _ in range(3)))
    b = Pva(*(rng.normal(size=3) for _ in range(3)))
    return PvaSegment(0, T, a, b)


def test_hermite_matches_position_velocity_acceleration_at_both_ends() -> None:
    seg = _segment(np.random.default_rng(1))
    p, v, a = seg.sample(np.array([0.0, seg.duration_s]))
    for got, want in ((p, (seg.start.p, seg.end.p)), (v, (seg.start.v, seg.end.v)), (a, (seg.start.a, seg.end.a))):
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got[1], want[1], rtol=1e-9, atol=1e-6)


def test_hermite_reproduces_a_quintic_polynomial_exactly() -> None:
    c = np.array([0.1, -0.3, 2.0, 40.0, -5e3, 7e5])
    T = 1e-3

    def poly(t: float, d: int) -> float:
        return float(np.polyval(np.polyder(c[::-1], d), t))

    seg = PvaSegment(0, T, Pva(*(np.array([poly(0, d)]) for d in range(3))),
                     Pva(*(np.array([poly(T, d)]) for d in range(3))))
    tau = np.linspace(0, T, 11)
    p, v, a = seg.sample(tau)
    np.testing.assert_allclose(p[:, 0], [poly(t, 0) for t in tau], rtol=0, atol=1e-13)
    np.testing.assert_allclose(v[:, 0], [poly(t, 1) for t in tau], rtol=0, atol=1e-10)
    np.testing.assert_allclose(a[:, 0], [poly(t, 2) for t in tau], rtol=0, atol=1e-6)


def test_derivatives_are_consistent_by_finite_differences() -> None:
    seg = _segment(np.random.default_rng(2))
    tau = np.linspace(0, seg.duration_s, 20001)
    p, v, a = seg.sample(tau)
    h = tau[1] - tau[0]
    np.testing.assert_allclose(np.gradient(p[:, 0], h)[1:-1], v[1:-1, 0], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(np.gradient(v[:, 0], h)[1:-1], a[1:-1, 0], rtol=1e-4, atol=1.0)
    np.testing.assert_array_equal(seg.positions(tau), p)

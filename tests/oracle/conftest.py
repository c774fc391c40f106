"""The oracle tier: LinuxCNC's interpreter from the cache (fetched by `make test`, or here). Without it the
tier is skipped with the reason, and the reason is repeated in the terminal summary, never silently."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from trajectory_node.linuxcnc import LinuxCnc
from trajectory_node.linuxcnc_tree import LinuxCncUnavailable, ensure_tree

_UNAVAILABLE: list[str] = []


@pytest.fixture(scope="session")
def linuxcnc_tree() -> object:
    try:
        return ensure_tree()
    except LinuxCncUnavailable as exc:
        if not _UNAVAILABLE:
            _UNAVAILABLE.append(str(exc))
        pytest.skip(f"oracle tier skipped: LinuxCNC's interpreter is not available: {exc}")


@pytest.fixture(scope="session")
def linuxcnc(linuxcnc_tree: object) -> Iterator[LinuxCnc]:
    """One interpreter worker for the session, with the reference machine's kerf table."""
    from hybridpos.config import load_config

    with LinuxCnc(load_config().kerf.kerf_width_m, linuxcnc_tree) as lc:  # type: ignore[arg-type]
        yield lc


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if _UNAVAILABLE:
        terminalreporter.write_line(f"ORACLE TIER SKIPPED (LinuxCNC differential tests): {_UNAVAILABLE[0]}",
                                    yellow=True, bold=True)

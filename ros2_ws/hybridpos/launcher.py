"""The ROS engine's launcher: the four nodes and the recorder (and, when asked, the live view) as separate OS
processes (DESIGN §7).

Each child runs its console script in a private ROS_DOMAIN_ID with localhost-only discovery and its DDS
transports bound to the loopback interface (ros2_ws/config/fastdds_localhost.xml), its output in a log
file. The run ends when the recorder has seen the last stamp on every per-cycle topic (it then closes the
bag and exits 0); a node that has done its last cycle exits 0 by itself meanwhile (hybridpos.nodebase). If any
child exits otherwise first, or on Ctrl-C, SIGTERM or SIGHUP, the launcher notices within
0.5 s, stops the nodes (SIGINT, then SIGTERM, then SIGKILL), then the recorder, so everything is down and
the bag is closed within 5 s, and reports the child with the last lines of its log, what the bag holds
(closed, or cut up to which cycle) and where the logs were kept (ROS's log directory, as rcl does; the
logs of a run that succeeds are not kept).
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from hybridpos import contract
from hybridpos.config import CONFIG_DIR
from hybridpos.errors import RunFailed
from hybridpos.run_failure import failure_report, log_tail

POLL_PERIOD_S = 0.05
RECORDER_GRACE_S = 10.0  # after every node ended by itself, the recorder's time to see the last stamps
STOP_GRACE_S = (1.5, 1.0)  # after SIGINT, after SIGTERM; then SIGKILL
DOMAIN_RANGE = range(1, 101)  # ROS_DOMAIN_ID values for private runs (0, the default, is left alone)
DDS_PROFILES = CONFIG_DIR / "fastdds_localhost.xml"
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child: get SIGTERM if the launcher dies, so no node outlives it."""
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


class DomainLease:
    """A ROS_DOMAIN_ID no other hybridpos run on this machine holds (a lock file per id)."""

    def __init__(self) -> None:
        self._file: IO[str] | None = None
        self.domain_id = -1
        for domain_id in DOMAIN_RANGE:
            f = open(Path(tempfile.gettempdir()) / f"hybridpos-domain-{domain_id}.lock", "w")  # noqa: SIM115 (held)
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            self._file, self.domain_id = f, domain_id
            return
        raise RunFailed("no free ROS_DOMAIN_ID for a private run (all lock files in use)")

    def release(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def loopback_dds_environment() -> dict[str, str]:
    """The environment that keeps DDS on this machine: discovery and every socket on the loopback interface
    (ros2_ws/config/fastdds_localhost.xml says why the range is SYSTEM_DEFAULT, not LOCALHOST); a profiles
    file the user set is kept."""
    profiles = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or str(DDS_PROFILES)
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": profiles,
            "FASTDDS_DEFAULT_PROFILES_FILE": profiles}


def private_environment(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1", **loopback_dds_environment())
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def console_script(name: str) -> str:
    """The path of one of our console scripts, next to the running interpreter first."""
    beside = Path(sys.executable).parent / name
    found = str(beside) if beside.exists() else shutil.which(name)
    if not found:
        raise RunFailed(f"console script '{name}' not found; install hybridpos (make demo does it)")
    return found


def ros_args(params: dict[str, object]) -> list[str]:
    args = ["--ros-args"]
    for key, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ["-p", f"{key}:={text}"]
    return args


def namespace_args(namespace: str) -> list[str]:
    """ROS arguments that put a process under `namespace` (none for the default one), /clock included: rclpy's
    time source subscribes the absolute /clock, which a namespace does not move."""
    if not namespace.strip("/"):
        return []
    return ["-r", f"__ns:={contract.namespaced('', namespace)}",
            "-r", f"{contract.CLOCK.name}:={contract.namespaced(contract.CLOCK.name, namespace)}"]


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen | None = None
    _log: IO[bytes] | None = field(default=None, repr=False)

    def start(self, env: dict[str, str]) -> None:
        self._log = open(self.log_path, "wb")  # noqa: SIM115 (the child writes it until `close`)
        self.process = subprocess.Popen(self.argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True,
                                        preexec_fn=_die_with_parent)

    def poll(self) -> int | None:
        return None if self.process is None else self.process.poll()

    @property
    def frozen(self) -> bool:
        """The process is stopped (state T in /proc/<pid>/stat: SIGSTOP, a debugger), not merely slow."""
        if self.process is None or self.process.poll() is not None:
            return False
        try:
            return Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("T", "t")
        except (OSError, IndexError):
            return False

    def tail(self) -> str:
        return log_tail(self.log_path)

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def stop(children: Sequence[Child]) -> None:
    """SIGINT, wait, SIGTERM, wait, SIGKILL: every child is gone when this returns. A stopped (SIGSTOP) child
    is continued after each signal, so it can still end cleanly (the recorder closes its bag)."""
    running = [c for c in children if c.poll() is None]
    for sig, grace in ((signal.SIGINT, STOP_GRACE_S[0]), (signal.SIGTERM, STOP_GRACE_S[1]), (signal.SIGKILL, 1.0)):
        for c in running:
            with contextlib.suppress(ProcessLookupError):
                c.process.send_signal(sig)
                if sig != signal.SIGKILL and c.frozen:
                    c.process.send_signal(signal.SIGCONT)
        deadline = time.monotonic() + grace
        while running and time.monotonic() < deadline:
            running = [c for c in running if c.poll() is None]
            time.sleep(0.01)
        if not running:
            break
    for c in children:
        c.close()


@dataclass(frozen=True)
class LaunchResult:
    wall_time_s: float  # from the nodes' start to the recorder's end
    cpu_s: dict[str, float]  # user + system CPU seconds per child at the end
    cpu_timeline: list[tuple[float, dict[str, float]]]  # (wall clock time.time(), cpu_s) every poll


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopSignal(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP received by the launcher: it stops the run as Ctrl-C does."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signal_name = signal.Signals(signum).name


@contextlib.contextmanager
def stop_signals() -> Iterator[Callable[[], None]]:
    """While the block runs, each of STOP_SIGNALS raises StopSignal in the main thread (once: later ones
    are ignored, so that stopping the children is not interrupted); yields `hold()`, which ignores them from
    then on. Outside the main thread (signals go to the main thread only) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    held = False

    def hold() -> None:
        nonlocal held
        held = True

    def handler(signum: int, _frame: object) -> None:
        if not held:
            hold()
            raise StopSignal(signum)

    previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield hold
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def exit_description(code: int) -> str:
    """'exited with code 1', or 'was killed by SIGKILL (code -9)'."""
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"exited with code {code} (killed by {signal.Signals(-code).name})"
    return f"exited with code {code}"


class Graph:
    """The four nodes and the recorder for one run; `run()` blocks until the end or a failure. With
    `live_view_args` the live view (hybridpos.live_view) runs beside them and is stopped with the nodes.

    A failure (RunFailed) names what happened, what the bag at `bag_path` holds and where the logs were kept."""

    def __init__(self, node_params: dict[str, dict[str, object]], recorder_args: list[str], log_dir: Path,
                 bag_path: Path | None = None, live_view_args: list[str] | None = None, *,
                 node_args: dict[str, list[str]] | None = None, helpers: dict[str, list[str]] | None = None) -> None:
        """`node_args`: more ROS arguments per node, after the parameters (remaps, the user's --ros-args);
        `helpers`: more processes (name → argv) in the run's domain, started, watched and stopped like the nodes
        (the ROS engine's test fixtures)."""
        self.log_dir, self.bag_path = log_dir, bag_path
        log_dir.mkdir(parents=True, exist_ok=True)
        self.recorder = Child("recorder", [console_script("hybridpos_recorder"), *recorder_args],
                              log_dir / "recorder.log")
        extra = node_args or {}
        self.nodes = [Child(name, [console_script(name), *ros_args(node_params.get(name, {})), *extra.get(name, [])],
                            log_dir / f"{name}.log") for name in contract.NODES]
        self.nodes += [Child(name, argv, log_dir / f"{name}.log") for name, argv in (helpers or {}).items()]
        if live_view_args is not None:
            self.nodes.append(Child("live_view", [console_script("hybridpos_live_view"), *live_view_args],
                                    log_dir / "live_view.log"))

    def run(self, timeout_s: float, domain_id: int | None = None) -> LaunchResult:
        """`domain_id`: run in that ROS domain (shared, e.g. with machines in other namespaces), not in a
        private one."""
        lease = DomainLease() if domain_id is None else None
        env = private_environment(lease.domain_id if lease is not None else domain_id)
        with stop_signals() as hold:
            try:
                outcome = self._watch(env, timeout_s)
            except KeyboardInterrupt as exc:
                outcome = (f"interrupted ({exc.signal_name if isinstance(exc, StopSignal) else 'SIGINT'})", None)
            finally:
                hold()
                stop(self.nodes)
                stop([self.recorder])
                if lease is not None:
                    lease.release()
        if isinstance(outcome, LaunchResult):
            return outcome
        what, child = outcome
        raise RunFailed(failure_report(what, None if child is None else child.log_path, self.log_dir, self.bag_path))

    def _watch(self, env: dict[str, str], timeout_s: float) -> LaunchResult | tuple[str, Child | None]:
        """Start the children and poll them: the result at the recorder's clean end, else (what, which child)."""
        started = time.monotonic()
        self.recorder.start(env)
        for node in self.nodes:
            node.start(env)
        cpu: dict[str, float] = {}
        timeline: list[tuple[float, dict[str, float]]] = []
        ended: float | None = None  # when every node had exited 0
        while True:
            cpu.update(_children_cpu(self.nodes + [self.recorder]))
            timeline.append((time.time(), dict(cpu)))
            code = self.recorder.poll()
            if code == 0:
                cpu.update(_children_cpu(self.nodes))
                return LaunchResult(time.monotonic() - started, cpu, timeline)
            for child in (self.recorder, *self.nodes):
                code = child.poll()
                if code is not None and not (code == 0 and child in self.nodes):  # a node's own end is exit 0
                    what = f"{child.name} {exit_description(code)} before the run ended"
                    return what + self._frozen_behind(child), child
            if ended is None and all(c.poll() == 0 for c in self.nodes if c.name in contract.NODES):
                ended = time.monotonic()
            if ended is not None and time.monotonic() - ended > RECORDER_GRACE_S:
                return (f"every node ended after its last cycle, but the recorder did not see the last stamp "
                        f"within {RECORDER_GRACE_S:g} s"), self.recorder
            if time.monotonic() - started > timeout_s:
                return f"the run did not finish within {timeout_s:.0f} s", None
            time.sleep(POLL_PERIOD_S)

    def _frozen_behind(self, child: Child) -> str:
        """Names the other children that are stopped (a lockstep timeout's cause is the frozen node)."""
        frozen = [c.name for c in (*self.nodes, self.recorder) if c is not child and c.frozen]
        if not frozen:
            return ""
        return (f"; {', '.join(frozen)} {'is' if len(frozen) == 1 else 'are'} frozen (process stopped, state T: "
                f"SIGSTOP or a debugger), so {child.name} waited in vain")


def _children_cpu(children: Sequence[Child]) -> dict[str, float]:
    """CPU seconds (user + system) of each running child, from /proc; exited children are left out."""
    ticks = os.sysconf("SC_CLK_TCK")
    cpu = {}
    for c in children:
        try:
            fields = Path(f"/proc/{c.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
            cpu[c.name] = (int(fields[11]) + int(fields[12])) / ticks
        except (OSError, IndexError, AttributeError):
            continue
    return cpu

"""What a failed graph run tells its user: what happened, what the bag holds, where the logs are, and the
last lines of the failing process' log.

The run's temporary folder is removed on every exit path, so the logs of a failed run are copied to ROS's
log directory ($ROS_LOG_DIR, else $ROS_HOME/log, else ~/.ros/log: where rcl writes the nodes' own logs)
under hybridpos-run-<time>-<suffix>/. What the bag holds is read from the bag itself (hybridpos.bagio):
closed, or cut (its recorder was killed or could not write) with the last cycle every per-cycle topic
holds, never assumed from how the recorder was stopped.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

from hybridpos.contract import ns_to_seconds
from hybridpos.errors import BagError

LOG_TAIL_LINES = 12


def ros_log_dir() -> Path:
    if os.environ.get("ROS_LOG_DIR"):
        return Path(os.environ["ROS_LOG_DIR"])
    return Path(os.environ.get("ROS_HOME") or Path.home() / ".ros") / "log"


def keep_logs(log_dir: Path) -> Path:
    """A copy of `log_dir` in ROS's log directory (OSError when it cannot be made)."""
    root = ros_log_dir()
    root.mkdir(parents=True, exist_ok=True)
    target = Path(tempfile.mkdtemp(prefix=f"hybridpos-run-{time.strftime('%Y%m%d-%H%M%S')}-", dir=root))
    shutil.copytree(log_dir, target, dirs_exist_ok=True)
    return target


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last `lines` lines of a log file, indented ('' when it is empty or unreadable)."""
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return "\n".join(f"    {line}" for line in text[-lines:])


def bag_report(path: Path) -> str:
    """One sentence on what the bag at `path` holds, read from it."""
    from hybridpos.bagio import open_bag

    try:
        info = open_bag(path)
    except BagError as exc:
        return f"The bag cannot be read ({exc}): nothing of the run is usable."
    last = info.last_complete_stamp_ns
    held = ("no complete cycle" if last is None
            else f"every cycle up to stamp {last} ns ({ns_to_seconds(last):.3f} s)")
    if info.cut:
        return (f"The bag {path} was cut ({info.cut_reason}): it holds {held}, up to its last complete chunk; "
                f"`hybridpos inspect {path}` reads it.")
    return f"The bag {path} is closed; it holds {held}."


def failure_report(what: str, child_log: Path | None, log_dir: Path, bag_path: Path | None) -> str:
    """The message of a failed run: `what` happened, the bag, where the logs were kept, the tail of
    `child_log` (the failing process' log, if one failed)."""
    parts = [f"{what}; every process was stopped."]
    if bag_path is not None:
        parts.append(bag_report(bag_path))
    try:
        parts.append(f"The logs are kept in {keep_logs(log_dir)}.")
    except OSError as exc:
        parts.append(f"The logs could not be kept ({exc.strerror or exc}).")
    text = " ".join(parts)
    if child_log is not None:
        tail = log_tail(child_log)
        text += f"\nLast lines of {child_log.name}:\n{tail}" if tail else f"\n{child_log.name} is empty."
    return text

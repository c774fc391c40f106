"""An output file checked before the work that fills it starts (a bag after a 10-minute run is too late).

Missing parent directories are created (as `mkdir -p` does); anything else that would stop the file from
being written (a parent that is a file, a directory that is read-only or refuses new files, e.g. /proc, a
path that is a directory) is a BadInputError (exit 2) naming the option, the path and the reason.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hybridpos.errors import BadInputError


def writable_file(path: Path, option: str) -> Path:
    """`path`, with its parent directories created and a file known to be creatable there."""
    def refuse(reason: str) -> BadInputError:
        return BadInputError(f"{option} {path}: {reason}")

    if path.is_dir():
        raise refuse("is a directory; give a file path")
    ancestor = next(p for p in (path.parent, *path.parent.parents) if p.exists())
    if not ancestor.is_dir():
        raise refuse(f"{ancestor} is a file, not a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise refuse(f"cannot create the directory {path.parent} ({exc.strerror})") from None
    try:
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.probe-"):
            pass
    except OSError as exc:
        raise refuse(f"cannot create a file in {path.parent} ({exc.strerror})") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise refuse("the file exists and is read-only")
    return path

"""LinuxCNC's interpreter without installing LinuxCNC: Debian's `linuxcnc-uspace` and `libboost-python1.74.0`
fetched with `apt-get download` and unpacked with `dpkg -x` into a cache folder (no real-time kernel, no GUI,
none of the ~480 packages a full `apt-get install` pulls).

The unpacked tree holds the standalone interpreter `usr/bin/rs274` (program in, canonical moves out, printed
with 4 decimals) and the Python module `gcode` (the same interpreter library, librs274, as AXIS uses it for its
preview: every canonical move as doubles, with its program line). Both find their libraries through
LD_LIBRARY_PATH = usr/lib:usr/lib/x86_64-linux-gnu of the tree; `gcode` is built for Debian's python3.11.

Cache: $HYBRIDPOS_CACHE/linuxcnc, else ~/.cache/hybridpos/linuxcnc. Fetching is idempotent (a `.complete`
marker names the packages unpacked); `python -m trajectory_node.linuxcnc_tree` fetches and prints where, or why not.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hybridpos.errors import BadInputError

PACKAGES = ("linuxcnc-uspace", "libboost-python1.74.0")
SYSTEM_PYTHON = Path("/usr/bin/python3.11")  # the ABI the package's `gcode` module is built for
MARKER = ".complete"


class LinuxCncUnavailable(BadInputError):
    """LinuxCNC's interpreter cannot be had here (no Debian registry, no apt-get, no python3.11)."""


@dataclass(frozen=True)
class LinuxCncTree:
    """An unpacked LinuxCNC: where its interpreter, libraries and Python modules are."""

    root: Path

    @property
    def rs274(self) -> Path:
        return self.root / "usr" / "bin" / "rs274"

    @property
    def python_path(self) -> Path:
        return self.root / "usr" / "lib" / "python3" / "dist-packages"

    @property
    def examples(self) -> Path:
        return self.root / "usr" / "share" / "doc" / "linuxcnc" / "examples"

    def environment(self, home: Path) -> dict[str, str]:
        """The environment of an interpreter process: its libraries, and a private HOME (LinuxCNC keeps its
        tool table in $HOME/.tool.mmap, so two processes sharing HOME would share one tool table)."""
        libs = f"{self.root / 'usr' / 'lib'}:{self.root / 'usr' / 'lib' / 'x86_64-linux-gnu'}"
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env.update(LD_LIBRARY_PATH=libs, HOME=str(home), PYTHONPATH=str(self.python_path), LC_ALL="C")
        return env


def cache_dir() -> Path:
    base = os.environ.get("HYBRIDPOS_CACHE")
    return (Path(base) if base else Path.home() / ".cache" / "hybridpos") / "linuxcnc"


def find_tree(root: Path | None = None) -> LinuxCncTree | None:
    """The unpacked tree if a complete one is in the cache, else None."""
    root = root or cache_dir()
    return LinuxCncTree(root) if (root / MARKER).is_file() else None


def ensure_tree(root: Path | None = None, *, announce: bool = True) -> LinuxCncTree:
    """The unpacked tree, fetched and unpacked first if the cache has none; LinuxCncUnavailable says why not."""
    root = root or cache_dir()
    tree = find_tree(root)
    if tree is None:
        if announce:
            print(f"fetching LinuxCNC's interpreter ({', '.join(PACKAGES)}) into {root} ...", file=sys.stderr)
        _fetch(root)
        tree = LinuxCncTree(root)
    if not SYSTEM_PYTHON.is_file():
        raise LinuxCncUnavailable(f"LinuxCNC's `gcode` module needs Debian's {SYSTEM_PYTHON} (apt-get install "
                                  "python3.11); it is not on this machine")
    return tree


def _run(cmd: list[str], cwd: Path) -> None:
    if shutil.which(cmd[0]) is None:
        raise LinuxCncUnavailable(f"`{cmd[0]}` not found: LinuxCNC's interpreter is fetched from Debian's "
                                  "packages, which needs a Debian system")
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip() or done.stdout.strip()).splitlines()[-1:] or ["no output"]
        raise LinuxCncUnavailable(f"`{' '.join(cmd)}` failed (exit {done.returncode}): {last[0]}; "
                                  "is Debian's package registry reachable (apt-get update)?")


def _fetch(root: Path) -> None:
    root.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="linuxcnc-", dir=root.parent) as tmp:
        work = Path(tmp)
        _run(["apt-get", "download", *PACKAGES], work)
        debs = sorted(work.glob("*.deb"))
        if len(debs) != len(PACKAGES):
            raise LinuxCncUnavailable(f"apt-get download gave {len(debs)} packages for {len(PACKAGES)} asked")
        tree = work / "tree"
        for deb in debs:
            _run(["dpkg", "-x", str(deb), str(tree)], work)
        (tree / MARKER).write_text("\n".join(d.name for d in debs) + "\n")
        if root.exists():
            shutil.rmtree(root)
        tree.rename(root)


def main() -> int:
    try:
        tree = ensure_tree()
    except LinuxCncUnavailable as exc:
        print(f"LinuxCNC's interpreter is not available: {exc}", file=sys.stderr)
        return 2
    debs = (tree.root / MARKER).read_text().split()
    print(f"LinuxCNC's interpreter: {tree.rs274} ({next(d for d in debs if d.startswith('linuxcnc'))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where `run` cannot write, or a parameter that no run could use: exit 2 before any work, on both engines."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from hybridpos import engine, launcher
from hybridpos.cli import main
from hybridpos.config import PROGRAM_DIR

PROGRAM = str(PROGRAM_DIR / "corner_r5.ngc")
ENGINES = ("ros", "batch")


class Started(Exception):
    """Raised in place of a run (a test whose run starts fails at once, instead of a minute later)."""


@pytest.fixture(autouse=True)
def no_run(monkeypatch: pytest.MonkeyPatch) -> None:
    def started(*_args: object, **_kwargs: object) -> None:
        raise Started

    monkeypatch.setattr(launcher.Graph, "run", started)
    monkeypatch.setattr(engine, "run", started)


@pytest.fixture
def read_only_dir(tmp_path: Path) -> Iterator[Path]:
    """A directory nobody may create files in: mode 0555, or (for root, whom modes do not stop) a read-only
    tmpfs mounted on it."""
    directory = tmp_path / "ro"
    directory.mkdir()
    if os.geteuid() != 0:
        directory.chmod(0o555)
        yield directory
        directory.chmod(0o755)
        return
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(directory)],
                      capture_output=True, check=False).returncode != 0:
        pytest.skip("running as root without the right to mount a read-only tmpfs")
    yield directory
    subprocess.run(["umount", str(directory)], check=True)


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize("engine_name", ENGINES)
@pytest.mark.parametrize(("where", "reason"), [
    ("{file}/run.mcap", "{file} is a file, not a directory"),
    ("{file}/sub/run.mcap", "{file} is a file, not a directory"),
    ("/proc/run.mcap", "cannot create a file in /proc"),
    ("/proc/self/run.mcap", "cannot create a file in /proc/self"),
    ("{tmp}", "is a directory"),
])
def test_a_bag_path_that_cannot_be_written_is_refused_up_front(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                                              engine_name: str, where: str, reason: str) -> None:
    file = tmp_path / "a_file"
    file.write_text("")
    bag = where.format(file=file, tmp=tmp_path)
    code, err = _run(capsys, "run", PROGRAM, "--engine", engine_name, "--bag", bag)
    assert code == 2, err
    assert f"--bag {bag}: {reason.format(file=file)}" in err and "Traceback" not in err


@pytest.mark.parametrize("engine_name", ENGINES)
def test_a_bag_in_a_read_only_directory_is_refused_up_front(capsys: pytest.CaptureFixture[str], read_only_dir: Path,
                                                            engine_name: str) -> None:
    code, err = _run(capsys, "run", PROGRAM, "--engine", engine_name, "--bag", str(read_only_dir / "run.mcap"))
    assert code == 2, err
    assert f"cannot create a file in {read_only_dir} (" in err


@pytest.mark.parametrize("engine_name", ENGINES)
def test_missing_bag_directories_are_created(tmp_path: Path, engine_name: str) -> None:
    bag = tmp_path / "new" / "dirs" / "run.mcap"
    with pytest.raises(Started):
        main(["run", PROGRAM, "--engine", engine_name, "--bag", str(bag)])
    assert bag.parent.is_dir() and list(bag.parent.iterdir()) == []  # the probe file is gone


@pytest.mark.parametrize("engine_name", ENGINES)
@pytest.mark.parametrize(("value", "reason"), [("inf", "is not a finite number"), ("1e9", "out of range"),
                                               ("500", "out of range"), ("nan", "is not a finite number")])
def test_a_cutoff_no_run_can_use_is_refused_before_any_node_starts(capsys: pytest.CaptureFixture[str],
                                                                   engine_name: str, value: str, reason: str) -> None:
    code, err = _run(capsys, "run", PROGRAM, "--engine", engine_name, "--no-bag", "--strategy", "frequency_split",
                     "--cutoff-frequency-hz", value)
    assert code == 2, err
    assert "cutoff_frequency_hz" in err and reason in err and "Traceback" not in err


def test_a_replay_output_that_cannot_be_written_is_refused_up_front(capsys: pytest.CaptureFixture[str],
                                                                   tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    bag.write_bytes(b"not read before the output is checked")
    code, err = _run(capsys, "replay", str(bag), "--node", "compensator_node", "--out", "/proc/replay.mcap")
    assert code == 2 and "--out /proc/replay.mcap: cannot create a file in /proc" in err


def test_plot_of_a_directory_says_it_is_one(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run(capsys, "plot", str(tmp_path))
    assert code == 2
    assert f"{tmp_path}: is a directory; give the path of an .mcap file" in err

"""`hybridpos plot`: contour error and path speed as drawn, and the four PNGs of one run."""

from pathlib import Path

import numpy as np
import pytest

from compensator_node.strategy import StrategySettings
from hybridpos import engine
from hybridpos.cli import main
from hybridpos.config import load_config
from hybridpos.geometry import Arc, Line
from hybridpos.plots import contour_error_m, path_speed_m_s, sample_path_m
from hybridpos.programs import corner_gcode
from hybridpos.recording import FineSeries
from trajectory_node.gcode import parse_program


def test_contour_error_is_the_xy_distance_to_the_nearest_segment() -> None:
    corner = np.array([0.1, 0.0, 0.0])
    segments = [Line(np.zeros(3), corner), Line(corner, np.array([0.1, 0.1, 0.0]))]
    points = np.array([[0.05, 3e-5, 0.2], [0.1 + 7e-6, 0.05, 0.0], [0.12, -0.02, 0.0]])
    np.testing.assert_allclose(contour_error_m(segments, points), [3e-5, 7e-6, np.hypot(0.02, 0.02)], atol=1e-15)


def test_sampled_path_lies_on_the_arc_and_keeps_its_ends() -> None:
    program = parse_program(corner_gcode(5.0), "corner.ngc")
    segments = program.cutting_segments()
    arc = next(s for s in segments if isinstance(s, Arc))
    points = sample_path_m([arc], step_m=1e-4)
    assert contour_error_m([arc], points).max() < 1e-12
    np.testing.assert_allclose(points[[0, -1], :2], [[-0.005, 0.0], [0.0, 0.005]], atol=1e-9)


def test_path_speed_of_uniform_motion_is_its_speed() -> None:
    t_ns = np.arange(0, 50_000_000, 100_000)
    points = np.column_stack([0.35 * t_ns / 1e9, -0.1 * t_ns / 1e9, np.zeros(len(t_ns))])
    speed = path_speed_m_s(FineSeries(t_ns, points))
    np.testing.assert_allclose(speed, np.hypot(0.35, 0.1), rtol=1e-9)


def test_a_run_gives_four_pngs(tmp_path: Path) -> None:
    from hybridpos.plots import plot_recording

    config = load_config()
    program = parse_program(corner_gcode(20.0, feed_m_min=50.0), "corner_r20_f50.ngc", travel=config.travel)
    recording = engine.run(program, StrategySettings("frequency_split"), config).recording
    paths = plot_recording(recording, tmp_path / "plot", "corner")
    assert [p.name for p in paths] == ["corner_path.png", "corner_error.png", "corner_scanner.png",
                                       "corner_speed.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_plot_of_a_missing_bag_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", str(tmp_path / "nope.mcap"), "--out-dir", str(tmp_path)]) == 2
    assert "nope.mcap: no such file; give the path of an .mcap bag" in capsys.readouterr().err


def test_foxglove_layout_shows_the_contract_topics_in_its_panels() -> None:
    import json

    from hybridpos import contract
    from hybridpos.config import CONFIG_DIR

    layout = json.loads((CONFIG_DIR / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node: object) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])  # type: ignore[index]

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    assert set(panels["3D!paths"]["topics"]) == {"/trajectory/path", "/tcp/actual", "/machine/tcp_true"}
    plotted = {p["value"].split(".")[0] for key, cfg in panels.items() if key.startswith("Plot!") for p in cfg["paths"]}
    assert {"/tcp/error", "/scanner/state", contract.TF.name} <= plotted
    machine = panels["3D!machine"]
    urdf = machine["layers"]["urdf"]  # the gantry from robot_description, its links placed by /tf and /tf_static
    assert (urdf["layerId"], urdf["sourceType"], urdf["topic"], urdf["controlMode"]) == (
        "foxglove.Urdf", "topic", contract.ROBOT_DESCRIPTION.name, "transforms")
    shown = plotted | set(panels["3D!paths"]["topics"]) | set(machine["topics"]) | {urdf["topic"]}
    assert shown <= set(contract.TOPICS_BY_NAME)

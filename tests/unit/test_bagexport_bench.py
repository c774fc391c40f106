"""bench_batch measures what it says: the engine, the bag, the plant alone and both serializers."""

from __future__ import annotations

from hybridpos.bench.batch_speed import bench_batch
from hybridpos.config import PROGRAM_DIR


def test_bench_batch_reports_consistent_figures_and_hand_cdr_beats_rclpy() -> None:
    result = bench_batch(PROGRAM_DIR / "corner_r5.ngc", repeats=1)
    assert result["cycles"] == 969 and result["simulated_s"] == 0.968
    batch, bagged, plant = result["batch"], result["batch_with_bag"], result["plant_alone"]
    assert bagged["wall_s"] > batch["wall_s"] > plant["wall_s"] > 0  # the engine steps the plant and more
    ratio = plant["realtime_factor"] / batch["realtime_factor"]  # of the rounded factors
    assert abs(result["plant_over_batch"] - ratio) <= 0.02 * ratio
    assert result["target_batch_within_2x_of_plant"] == (result["plant_over_batch"] <= 2.0)
    assert bagged["bag_bytes"] > 100_000
    serialize = result["serialize_us_per_cycle"]
    assert serialize["cdrwrite"] * 3 < serialize["rclpy_serialize_message"]

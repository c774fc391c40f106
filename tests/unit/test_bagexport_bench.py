"""bench_batch runs what it names and judges every target it has (the figures: `hybridpos bench batch`)."""

from __future__ import annotations

from hybridpos.bench.batch_speed import bench_batch
from hybridpos.config import PROGRAM_DIR


def test_bench_batch_measures_the_named_program_and_judges_its_targets() -> None:
    result = bench_batch(PROGRAM_DIR / "corner_r5.ngc", repeats=1)
    assert result["cycles"] == 969 and result["simulated_s"] == 0.968
    assert result["batch_with_bag"]["bag_bytes"] > 100_000  # the bag of the whole run was written and timed
    assert [row["label"] for row in result["required"]] == [
        "batch engine CPU per cycle ÷ plant alone's", "bag load (bagio.load_recording) per cycle",
        "scoring (score_recording) per cycle", "cdrwrite speed-up over rclpy serialize_message"]
    assert all(isinstance(row["met_required"], bool) for row in result["required"])

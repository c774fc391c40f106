"""`hybridpos bench bagread` compares like with like: the three decoders give the same arrays (it checks them)."""

from __future__ import annotations

from hybridpos.bench.bagread_speed import BULK, bench_bagread
from hybridpos.config import PROGRAM_DIR


def test_bagread_bench_decodes_the_same_columns_three_ways_and_says_which_to_keep() -> None:
    result = bench_bagread(PROGRAM_DIR / "corner_r5.ngc", repeats=1)
    assert result["messages"] > 10 * len(BULK)
    assert set(result["decode_s"]) == {"cdrread", "rosbags", "mcap_ros2"}
    assert all(s > 0 for s in result["decode_s"].values())
    assert result["verdict"].startswith(("keep cdrread", "decode with the library"))

"""The accuracy rows with the dynamic scanner: its lag costs accuracy, the pre-compensation gives it back."""

import pytest

from hybridpos.bench.accuracy_dynamic import accuracy_rows_dynamic


@pytest.mark.slow
def test_precompensation_restores_the_ideal_scanner_accuracy() -> None:
    rows = {r["case"]: r for r in accuracy_rows_dynamic()}
    acc = rows["mousehole 21 m/min, kalman_acc"]
    assert acc["max_um"] > 30.0  # 0.33 ms of galvo lag on ≈ 0.3 m/s of compensation: tens of µm
    assert acc["max_precompensated_um"] <= 20.0  # issue 6's required figure for the ideal scanner
    for radius in (2, 5, 10, 20):
        row = rows[f"corner r = {radius} mm at 21 m/min, kalman_acc"]
        assert row["max_precompensated_um"] <= 30.0  # issue 6's required figure per corner
        assert row["max_um"] > 2 * row["max_precompensated_um"]
    assert rows["r18 corner at 50 m/min, kalman_acc"]["max_precompensated_um"] <= 150.0
    assert rows["mousehole 21 m/min, none"]["max_precompensated_um"] is None

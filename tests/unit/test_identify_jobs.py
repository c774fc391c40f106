"""The identification jobs: the centre runs give the schedule's y = 0 model, so `--schedule` leaves it out."""

from __future__ import annotations

import numpy as np
import pytest

from compensator_node.identify import IdentificationSettings
from hybridpos import model_cache
from hybridpos.config import load_config
from hybridpos.contract import AXES
from hybridpos.identification import identify_axis, identify_axis_fits
from hybridpos.model_cache import CENTRE_Y_M, SCHEDULE_IDENTIFICATION, Job, schedule_jobs
from sim_node.plant import Plant


def _missing(present: set[tuple[str, float | None]]):  # type: ignore[no-untyped-def]
    def missing_axes(config, signal, model_dir=None, at_y_m=None, require=()):  # type: ignore[no-untyped-def]
        return [a for a in AXES if (a, at_y_m) not in present]
    return missing_axes


def test_schedule_leaves_out_y0_when_the_centre_models_are_stored(monkeypatch: pytest.MonkeyPatch) -> None:
    centre = {(a, None) for a in AXES} | {(a, CENTRE_Y_M) for a in AXES}  # what `identify --axis all` stores
    monkeypatch.setattr(model_cache, "missing_axes", _missing(centre))
    jobs = schedule_jobs(load_config(), "acc")
    assert {j.at_y_m for j in jobs} == {-0.8, -0.4, 0.4, 0.8} and len(jobs) == 12
    assert all(j.settings == SCHEDULE_IDENTIFICATION and len(j.fits()) == 1 for j in jobs)


def test_an_empty_cache_gets_y0_with_the_centre_model(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(model_cache, "missing_axes", _missing(set()))
    together = [j for j in schedule_jobs(load_config(), "acc") if j.at_y_m is None]
    assert [j.axis for j in together] == list(AXES)
    assert together[0].fits() == [(IdentificationSettings(), None), (SCHEDULE_IDENTIFICATION, CENTRE_Y_M)]
    assert Job("acc", "x", 0.4, SCHEDULE_IDENTIFICATION).fits() == [(SCHEDULE_IDENTIFICATION, 0.4)]


def test_fits_sharing_runs_may_differ_only_in_the_fit() -> None:
    config = load_config()
    with pytest.raises(ValueError, match="may differ only in"):
        identify_axis_fits(Plant(config), config, 2, "acc", [(IdentificationSettings(), None),
                                                             (IdentificationSettings(seed=2), 0.0)])


@pytest.mark.slow
def test_the_centre_runs_give_the_model_the_schedule_makes_at_y0() -> None:
    """Slow (two identifications of z, ≈ 1 min): the y = 0 model from the centre's runs is bit for bit the one an
    identification at y = 0 with the schedule's settings makes."""
    config = load_config()
    _, y0 = identify_axis_fits(Plant(config), config, 2, "acc", [(IdentificationSettings(), None),
                                                                 (SCHEDULE_IDENTIFICATION, CENTRE_Y_M)])
    alone = identify_axis(Plant(config), config, 2, "acc", SCHEDULE_IDENTIFICATION, at_y_m=CENTRE_Y_M)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(y0.model, name), getattr(alone.model, name))
    assert y0.model.metadata["at_y_m"] == CENTRE_Y_M and y0.model.metadata["velocity_dc_constrained"]

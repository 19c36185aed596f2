"""The parameter dataclasses refuse a bad field by name (params_check)."""

import pytest

from rexarm_sim.control.horn_offsets import HornOffsetParams
from rexarm_sim.control.place_correction import PlaceCorrectionParams
from rexarm_sim.control.slide.params import SlideParams
from rexarm_sim.policies.pocket_aim import PocketAimParams


@pytest.mark.parametrize("make,message", [
    (lambda: HornOffsetParams(outlier_m=0.0), "HornOffsetParams.outlier_m must be > 0, got 0.0"),
    (lambda: HornOffsetParams(iterations=0), "HornOffsetParams.iterations must be an integer >= 1, got 0"),
    (lambda: HornOffsetParams(settled=2.5), "HornOffsetParams.settled must be an integer >= 1, got 2.5"),
    (lambda: PlaceCorrectionParams(max_step_m=-1e-3), "PlaceCorrectionParams.max_step_m must be > 0, got -0.001"),
    (lambda: PocketAimParams(max_m=float("nan")), "PocketAimParams.max_m must be > 0, got nan"),
    (lambda: SlideParams(column_guard_tries=0), "SlideParams.column_guard_tries must be an integer >= 1, got 0"),
])
def test_a_bad_field_is_named_with_its_value(make, message):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value) == message


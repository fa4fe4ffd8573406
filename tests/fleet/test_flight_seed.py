"""A Flight's seed is checked where the Flight is made: a negative or non-integer seed is the project's
ParamError naming it, not numpy's message from deep inside the noise streams."""

import numpy as np
import pytest

from sitl_iasmc.fleet import Flight
from sitl_iasmc.params import ParamError


@pytest.mark.parametrize("seed", [-1, -(2**40), 1.5, "3", True, None])
def test_a_seed_that_is_not_an_integer_from_0_is_a_param_error_naming_it(paper, seed):
    with pytest.raises(ParamError) as err:
        Flight(paper, "smc", seed)
    assert str(err.value) == f"Flight seed must be an integer >= 0 (got {seed!r}, controller smc)"


def test_integer_seeds_from_0_are_flights(paper):
    assert [Flight(paper, "iasmc", s).seed for s in (0, 1, 2**63, np.int64(7))] == [0, 1, 2**63, 7]

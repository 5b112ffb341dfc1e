"""The one-pass prioritised sum (behaviours.rules.prioritised_sum_kernel) gives exactly the numbers of the
whole-array form it replaced (Reynolds 1987's prioritised acceleration allocation)."""

import numpy as np

from behaviours.reynolds import prioritised_sum


def _whole_array(requests, budget):
    """The numpy version, as it was: magnitudes by einsum, the budget used before each by cumsum."""
    mag = np.sqrt(np.einsum("rni,rni->rn", requests, requests))
    before = np.cumsum(mag, axis=0) - mag
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.clip((budget[None, :] - before) / mag, 0.0, 1.0)
    c[mag == 0.0] = 0.0
    return np.einsum("rn,rni->ni", c, requests)


def test_prioritised_sum_equals_the_whole_array_form():
    rng = np.random.default_rng(4)
    for _ in range(150):
        r, n = int(rng.integers(1, 10)), int(rng.integers(0, 800))
        req = rng.standard_normal((r, n, 3)) * rng.uniform(0.01, 10.0)
        req[rng.uniform(size=(r, n)) < 0.3] = 0.0       # rules that ask nothing
        req[rng.uniform(size=(r, n, 3)) < 0.1] = -0.0   # signed zeros
        budget = rng.uniform(0.0, 5.0, n)
        budget[::7] = 0.0                               # no budget at all
        want, got = _whole_array(req, budget), prioritised_sum(req, budget)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))

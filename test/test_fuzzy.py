"""The fuzzy basis of (29) with the Gaussian sets (45)."""

import math

import numpy as np
import pytest

from hover_afsmc.core.controllers.afsmc import fuzzy_basis, membership
from hover_afsmc.core.params import AfsmcParams

CENTERS = np.array(AfsmcParams().centers)


def test_basis_sums_to_one():
    rng = np.random.default_rng(3)
    z = rng.uniform(-2, 2, size=(50, 2))
    xi = fuzzy_basis(z, CENTERS, 0.14)
    assert xi.shape == (50, 7, 7)
    np.testing.assert_allclose(xi.sum(axis=(-1, -2)), 1.0, rtol=1e-12)
    assert np.all(xi >= 0)


@pytest.mark.parametrize('z, j, expect', [
    (0.0, 3, 1.0),
    (0.33, 4, 1.0),
    (0.33, 3, math.exp(-0.5 * (0.33 / 0.14) ** 2)),
    (-1.0, 0, 1.0),
    (0.5, 5, math.exp(-0.5 * ((0.5 - 0.67) / 0.14) ** 2)),
    (-0.8, 1, math.exp(-0.5 * ((-0.8 + 0.67) / 0.14) ** 2)),
])
def test_membership_matches_45(z, j, expect):
    assert membership(np.array(z), CENTERS, 0.14)[j] == pytest.approx(expect, rel=1e-12)


def test_basis_peaks_at_the_rule_of_the_input():
    xi = fuzzy_basis(np.array([0.67, -0.33]), CENTERS, 0.14)
    assert np.unravel_index(np.argmax(xi), xi.shape) == (5, 2)


def test_basis_is_finite_far_outside_the_sets():
    xi = fuzzy_basis(np.array([[40.0, -25.0], [1e6, 0.0]]), CENTERS, 0.14)
    assert np.all(np.isfinite(xi))
    np.testing.assert_allclose(xi.sum(axis=(-1, -2)), 1.0)
    assert xi[0, 6, 0] == pytest.approx(1.0)      # the outermost rule takes it all

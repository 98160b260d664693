"""Allocation (12) and the generalized inverse (19)."""

import numpy as np
import pytest

from hover_afsmc.core.allocation import allocation_matrix, Allocator, right_inverse
from hover_afsmc.core.params import PLANT_PRESETS


@pytest.mark.parametrize('preset', sorted(PLANT_PRESETS))
def test_right_inverse_is_an_inverse(preset):
    L = allocation_matrix(PLANT_PRESETS[preset])
    np.testing.assert_allclose(L @ right_inverse(L), np.eye(3), atol=1e-12)


def test_printed_inverse_of_19_is_singular():
    L = allocation_matrix(PLANT_PRESETS['paper'])
    assert np.linalg.matrix_rank(L.T @ L) == 3       # 4x4 of rank 3: no inverse


def test_allocation_signs():
    a = Allocator(PLANT_PRESETS['paper'])
    u = a.forces(np.array([1.0, 0.0, 0.0]))
    assert u[0] > 0 > u[2] and u[1] == pytest.approx(0.0) and u[3] == pytest.approx(0.0)
    np.testing.assert_allclose(a.L @ a.forces(np.array([0.3, -0.2, 0.1])), [0.3, -0.2, 0.1])

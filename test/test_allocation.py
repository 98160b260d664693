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


@pytest.mark.parametrize('preset', sorted(PLANT_PRESETS))
def test_pinv_and_the_right_inverse_agree(preset):
    """The perturbation the report runs: the other inverse, equal to rounding."""
    from hover_afsmc.core.allocation import generalized_inverse
    L = allocation_matrix(PLANT_PRESETS[preset])
    a, b = right_inverse(L), generalized_inverse(L, 'pinv')
    np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
    np.testing.assert_allclose(L @ b, np.eye(3), atol=1e-12)
    assert Allocator(PLANT_PRESETS[preset]).inverse == 'right_inverse'
    np.testing.assert_array_equal(Allocator(PLANT_PRESETS[preset], 'pinv').L_inv, b)
    with pytest.raises(ValueError, match='unknown inverse'):
        generalized_inverse(L, 'lstsq')


def test_a_controller_allocates_with_the_inverse_it_is_given():
    from hover_afsmc.core.controllers import make_controller
    p = PLANT_PRESETS['paper']
    ctrl = make_controller('lqr', p, 1e-3, inverse='pinv')
    assert ctrl.allocator.inverse == 'pinv'
    assert make_controller('lqr', p, 1e-3).allocator.inverse == 'right_inverse'

"""The fault model (18) with Table 1's modes, and the one validation of fault requests."""

import math

import numpy as np
import pytest

from hover_afsmc.core.faults import ActuatorFault, FaultMode, FaultModel, FaultSpecError
from hover_afsmc.core.faults import parse_fault

U = np.array([0.4, -0.3, 0.2, 0.1])


def test_normal_passes_the_command_through():
    fm = FaultModel()
    np.testing.assert_array_equal(fm.apply(U, 0.0, np.zeros(4)), U)


def test_loss_of_effectiveness_scales_one_actuator():
    fm = FaultModel()
    fm.schedule(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.25, None, 1.0))
    np.testing.assert_array_equal(fm.apply(U, 0.999, U), U)           # not yet
    np.testing.assert_array_equal(fm.apply(U, 1.0, U), [0.4, -0.075, 0.2, 0.1])


def test_lock_in_place_at_a_value_and_at_the_held_force():
    fm = FaultModel()
    fm.schedule(ActuatorFault(1, FaultMode.LOCK_IN_PLACE, 1.0, 0.7, 0.0))
    fm.schedule(ActuatorFault(4, FaultMode.LOCK_IN_PLACE, 1.0, None, 0.0))
    previous = np.array([9.0, 9.0, 9.0, -0.05])
    f = fm.apply(U, 0.0, previous)
    np.testing.assert_array_equal(f, [0.7, -0.3, 0.2, -0.05])
    # Stays stuck whatever is commanded afterwards.
    np.testing.assert_array_equal(fm.apply(U * 10, 0.001, f), [0.7, -3.0, 2.0, -0.05])
    status = fm.status()
    assert status[0]['mode'] is FaultMode.LOCK_IN_PLACE and status[0]['stuck_at'] == 0.7
    assert status[3]['stuck_at'] == -0.05


def test_equation_18_form():
    # u = lambda u_c + sigma (u_bar - lambda u_c) for each row of Table 1.
    fm = FaultModel()
    fm.schedule(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.6, None, 0.0))
    fm.schedule(ActuatorFault(3, FaultMode.LOCK_IN_PLACE, 1.0, 0.15, 0.0))
    f = fm.apply(U, 0.0, U)
    lam = np.array([1.0, 0.6, 0.0, 1.0])
    sigma = np.array([0.0, 0.0, 1.0, 0.0])
    u_bar = np.array([0.0, 0.0, 0.15, 0.0])
    np.testing.assert_allclose(f, lam * U + sigma * (u_bar - lam * U))


def test_clear_returns_to_normal():
    fm = FaultModel()
    fm.schedule(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.5, None, 0.0))
    fm.apply(U, 0.0, U)
    fm.clear()
    np.testing.assert_array_equal(fm.apply(U, 0.1, U), U)


def test_batch_faults_differ_per_member():
    fm = FaultModel((3,))
    fm.schedule_arrays(np.array([1, 2, 3]), np.array([1, 2, 0]), np.array([0.5, 1.0, 1.0]),
                       np.array([np.nan, 0.2, np.nan]), np.array([0.0, 0.0, 0.0]))
    u = np.tile(U, (3, 1))
    f = fm.apply(u, 0.0, u)
    np.testing.assert_allclose(f[0], [0.2, -0.3, 0.2, 0.1])
    np.testing.assert_allclose(f[1], [0.4, 0.2, 0.2, 0.1])
    np.testing.assert_allclose(f[2], U)


@pytest.mark.parametrize('spec, field', [
    ({'actuator': 0, 'mode': 'none'}, 'actuator'),
    ({'actuator': 5, 'mode': 'none'}, 'actuator'),
    ({'actuator': -1, 'mode': 'none'}, 'actuator'),
    ({'actuator': 2.5, 'mode': 'none'}, 'actuator'),
    ({'actuator': 'two', 'mode': 'none'}, 'actuator'),
    ({'mode': 'none'}, 'actuator'),
    ({'actuator': 1}, 'mode'),
    ({'actuator': 1, 'mode': 'explode'}, 'mode'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness'}, 'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': 0.0}, 'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': 1.0}, 'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': 1.5}, 'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': -0.1},
     'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': math.nan},
     'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': math.inf},
     'effectiveness'),
    ({'actuator': 1, 'mode': 'loss_of_effectiveness', 'effectiveness': 'half'},
     'effectiveness'),
    ({'actuator': 1, 'mode': 'lock_in_place', 'stuck_at': math.nan}, 'stuck_at'),
    ({'actuator': 1, 'mode': 'lock_in_place', 'stuck_at': 5.0}, 'stuck_at'),
    ({'actuator': 1, 'mode': 'none', 'at': math.nan}, 'at'),
    ({'actuator': 1, 'mode': 'none', 'at': 1.0}, 'at'),          # in the past (now = 2)
    ({'actuator': 1, 'mode': 'none', 'colour': 'red'}, 'colour'),
])
def test_bad_fault_requests_name_the_field(spec, field):
    with pytest.raises(FaultSpecError) as err:
        parse_fault(spec, input_limit=2.0, now=2.0)
    assert err.value.field == field
    assert str(err.value).startswith(field)


def test_good_requests_parse():
    f = parse_fault({'actuator': 2, 'mode': 'loss_of_effectiveness', 'effectiveness': 0.5},
                    now=3.0)
    assert (f.actuator, f.mode, f.effectiveness, f.at) == (
        2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.5, 3.0)
    f = parse_fault({'actuator': 4, 'mode': 'lip'})
    assert f.mode is FaultMode.LOCK_IN_PLACE and f.stuck_at is None
    with pytest.raises(FaultSpecError):
        parse_fault({'actuator': 1, 'mode': 'none', 'at': 31.0}, duration=30.0)

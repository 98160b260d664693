"""The bench's operating point and its other stages against their analytic answers.

The bias voltage, the thrust maps, (14) with its current limit, faults on the total
thrust, the rate limit on the desired angles, the yaw bearing and the encoders' zeros.
"""

import dataclasses
import math

import numpy as np
import pytest

from hover_afsmc.core import engine
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FaultModel, parse_fault
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.reference import LimitedWave, rate_limit, reference_table
from hover_afsmc.core.rig import Actuators, RigParams, Sensors, ThrustMap
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.core.params import ReferenceParams
from hover_afsmc.core.stepper import LoopStepper

HW = RigParams(rig='hardware')
DT = 0.001
K_F = 0.1188
QUANSER = HoverPlant(PLANT_PRESETS['quanser'])
PHYSICAL = dataclasses.replace(HW, thrust_map='physical')
ELECTRICAL = dataclasses.replace(HW, motor_model='electrical')


def _stepper(rig, plant=QUANSER):
    return LoopStepper(plant, FaultModel(), DT, rig=rig)


@pytest.mark.parametrize('rig', [HW, PHYSICAL, ELECTRICAL,
                                 dataclasses.replace(PHYSICAL, motor_model='electrical')])
def test_at_the_bias_the_rig_rests_in_equilibrium(rig):
    loop = _stepper(rig, HoverPlant(PLANT_PRESETS['paper']))     # with the gyroscopic term
    bias = ThrustMap(rig).force(2.0)
    for _ in range(3000):
        f = loop.step([2.0] * 4)
    assert loop.x == (0.0,) * 6
    np.testing.assert_allclose(f, [bias] * 4, rtol=1e-9)
    if rig.thrust_map == 'linear':
        assert bias == pytest.approx(2.0 * K_F, rel=1e-15)


def test_a_bias_of_zero_is_the_rig_at_rest_at_zero_volts():
    loop = _stepper(dataclasses.replace(HW, bias_voltage=0.0))
    assert np.array_equal(loop.step([0.0] * 4), np.zeros(4)) and loop.x == (0.0,) * 6


@pytest.mark.parametrize('drag, dead, bias', [(1e-6, 0.2, 2.0), (0.0, 0.0, 2.0),
                                              (1e-4, 0.5, 3.0), (1e-8, 1.0, 1.5)])
def test_the_physical_map_has_slope_k_f_at_the_bias(drag, dead, bias):
    rig = dataclasses.replace(PHYSICAL, prop_drag=drag, deadband_voltage=dead,
                              bias_voltage=bias)
    m = ThrustMap(rig)
    h = 1e-6
    slope = (m.force(bias + h) - m.force(bias - h)) / (2 * h)
    assert slope == pytest.approx(K_F, rel=1e-6)
    # A deadband, odd in the voltage, monotonic above it.
    assert m.force(0.999 * dead) == 0.0 and m.force(-3.0) == -m.force(3.0)
    v = np.linspace(dead + 0.01, 24.0, 500)
    assert np.all(np.diff(m.force(v)) > 0)
    # The steady speed solves (14) at rest: K_m (V - K_e w) / R = K_r w^2 + K_m V_dead / R.
    w = m.speed(5.0)
    assert 0.0182 * (5.0 - 0.0182 * w) / 0.83 == pytest.approx(
        drag * w * w + 0.0182 * dead / 0.83, rel=1e-9)
    np.testing.assert_allclose(m.volts_of_speed(m.speed(v)), v, rtol=1e-9)


def test_a_thrust_map_without_slope_at_the_bias_is_refused_in_one_line():
    with pytest.raises(ParameterError) as exc:
        dataclasses.replace(PHYSICAL, bias_voltage=0.1, deadband_voltage=0.2)
    assert 'thrust_map' in str(exc.value) and 'bias_voltage' in str(exc.value)
    assert '\n' not in str(exc.value)
    with pytest.raises(ParameterError, match='bias_voltage'):
        dataclasses.replace(HW, bias_voltage=30.0)
    with pytest.raises(ConfigError) as exc:
        resolve('normal', overrides=[parse_override('rig:=hardware'),
                                     parse_override('plant_sim:thrust_map:=physical'),
                                     parse_override('plant_sim:bias_voltage:=0.0')])
    assert 'thrust_map' in str(exc.value) and '\n' not in str(exc.value)
    for bad in ('plant_sim:thrust_scale:=[1.0, 1.0, 3.0, 1.0]',
                'plant_sim:encoder_offset:=[0.0, 0.7, 0.0]', 'plant_sim:current_limit:=-1.0',
                'plant_sim:command_rate_limit:=-5.0', 'plant_sim:yaw_coulomb:=-0.1'):
        with pytest.raises(ConfigError) as exc:
            resolve('normal', overrides=[parse_override(bad)])
        name = bad.split(':')[1]
        assert name in str(exc.value) and '\n' not in str(exc.value), bad


def test_the_current_limit_makes_a_thrust_slew_limit_of_k_f_k_e_k_m_i_over_j():
    rig = dataclasses.replace(ELECTRICAL, prop_drag=0.0, deadband_voltage=0.0)
    a = Actuators(rig, DT)
    f = [a.forces([24.0] * 4)[0] for _ in range(20)]
    slew = np.diff(f) / DT
    expect = K_F * 0.0182 * 0.0182 * 5.0 / 1.91e-6          # 103.0 N/s
    assert expect == pytest.approx(103.0, abs=0.1)
    np.testing.assert_allclose(slew, expect, rtol=1e-9)
    assert np.all(np.abs(a.current) == 5.0)
    # With the propeller's inertia three times the motor's, a quarter of it.
    a = Actuators(dataclasses.replace(rig, prop_inertia=3 * 1.91e-6), DT)
    f = [a.forces([24.0] * 4)[0] for _ in range(20)]
    np.testing.assert_allclose(np.diff(f) / DT, expect / 4, rtol=1e-9)


def test_without_a_current_limit_14_is_the_first_order_lag():
    # No drag, no friction: (14) is R J / K_m^2 = 4.8 ms from voltage to speed.
    rig = dataclasses.replace(ELECTRICAL, prop_drag=0.0, deadband_voltage=0.0,
                              current_limit=0.0)
    a = Actuators(rig, DT)
    tau = 0.83 * 1.91e-6 / 0.0182 ** 2
    out = [a.forces([3.0] * 4)[0] / K_F - 2.0 for _ in range(10)]
    np.testing.assert_allclose(out, 1 - np.exp(-DT * np.arange(1, 11) / tau), rtol=1e-9)


@pytest.mark.parametrize('thrust_map', ['linear', 'physical'])
def test_the_electrical_motor_settles_on_the_thrust_map(thrust_map):
    rig = dataclasses.replace(ELECTRICAL, thrust_map=thrust_map, current_limit=0.0)
    a = Actuators(rig, DT)
    for _ in range(500):
        f = a.forces([6.0, 1.0, 0.1, -4.0])
    v = np.array([6.0, 1.0, 0.1, -4.0])
    # Under the deadband (0.2 V) the motor's static friction holds the rotor.
    np.testing.assert_allclose(f, np.where(np.abs(v) > 0.2, ThrustMap(rig).force(v), 0.0),
                               rtol=1e-9, atol=1e-12)
    assert f[2] == 0.0


def test_faults_act_on_the_total_thrust_bias_and_command():
    plant = QUANSER
    rig = dataclasses.replace(HW, motor_tau=0.0)
    faults = FaultModel()
    faults.schedule(parse_fault({'actuator': 2, 'mode': 'loe', 'effectiveness': 0.5}))
    faults.schedule(parse_fault({'actuator': 3, 'mode': 'lip', 'stuck_at': 0.5}))
    loop = LoopStepper(plant, faults, DT, rig=rig)
    u = np.array([3.0, 3.0, 7.0, 2.0])           # volts: the bias and a command
    f = loop.step(u)
    np.testing.assert_allclose(f, [3.0 * K_F, 0.5 * 3.0 * K_F, 0.5, 2.0 * K_F], rtol=1e-15)
    # The loss at the operating point alone is a steady torque (2 V on u2, none commanded).
    f = loop.step([2.0] * 4)
    assert f[1] == pytest.approx(0.5 * 2.0 * K_F) and f[2] == 0.5
    assert 0.5 - 2.0 * K_F == pytest.approx(0.26, abs=0.005)   # stuck 0.26 N above it


def test_the_rate_limit_turns_a_step_into_a_ramp_of_60_deg_per_s():
    rate = math.radians(60.0)
    table = np.zeros((100, 3))
    table[:, 0] = math.radians(2.0)
    table[50:, 1] = -math.radians(1.0)
    out = rate_limit(table, rate, DT)
    k = np.arange(100)
    np.testing.assert_allclose(out[:, 0], np.minimum((k + 1) * rate * DT, math.radians(2.0)),
                               rtol=1e-12, atol=1e-15)
    assert np.argmax(out[:, 0] == math.radians(2.0)) == math.ceil(2.0 / 0.06) - 1
    np.testing.assert_allclose(out[:, 1], -np.clip((k - 49) * rate * DT, 0, math.radians(1.0)),
                               rtol=1e-12, atol=1e-15)
    assert np.array_equal(rate_limit(table, 0.0, DT), table)


def test_the_nodes_samples_equal_the_offline_table_bit_for_bit():
    params = ReferenceParams(amplitude=(2.0, -3.0, 1.0), period=(0.2, 0.3, 0.5))
    rate = math.radians(60.0)
    table = reference_table(params, 3000, DT, rate)
    wave = LimitedWave(params, DT, rate, keep=100)
    got = np.concatenate([wave.samples(a, a + 50) for a in range(0, 3000, 50)])
    assert np.array_equal(got, table)
    assert np.array_equal(wave.samples(2970, 3000), table[2970:])      # asked again
    assert np.array_equal(wave.samples(10, 60), table[10:60])           # from before it
    assert np.array_equal(LimitedWave(params, DT).samples(0, 3000),
                          reference_table(params, 3000, DT))


def test_the_rate_limit_is_the_benchs_and_the_scenario_follows_it():
    hw = resolve('normal', overrides=[parse_override('rig:=hardware')]).scenario
    assert hw.rig.reference_rate_limit == pytest.approx(math.radians(60.0))
    ideal = resolve('normal').scenario
    assert ideal.rig.reference_rate_limit == 0.0
    assert np.array_equal(engine.reference_table(ideal, 10),
                          reference_table(ideal.reference, 10, DT))
    assert np.abs(np.diff(engine.reference_table(hw, 9000), axis=0)).max() == pytest.approx(
        math.radians(60.0) * DT, rel=1e-9)
    ref = resolve('normal', overrides=[parse_override('rig:=hardware')]).node(
        'reference_generator')
    assert ref['rig'] == 'hardware' and ref['command_rate_limit'] == 60.0


def test_the_yaw_bearings_friction_decays_and_stops_the_yaw():
    j_psi = QUANSER.params.J_psi
    loop = LoopStepper(QUANSER, FaultModel(), DT, x0=[0, 0, 0, 0, 0, 0.5],
                       rig=dataclasses.replace(HW, yaw_coulomb=0.011, encoder_counts=0))
    rates = []
    for _ in range(20):
        loop.step([2.0] * 4)
        rates.append(loop.x[5])
    # K_faz r^2 of (11) slows it too; the Coulomb part takes tau_c dt / J_psi a step.
    drag = np.diff(rates) + 0.011 * DT / j_psi
    assert np.all(drag <= 0) and np.all(drag > -0.0091 * 0.25 * DT / j_psi * 1.01)
    loop = LoopStepper(QUANSER, FaultModel(), DT, x0=[0, 0, 0, 0, 0, 1e-5],
                       rig=dataclasses.replace(HW, yaw_coulomb=0.011))
    loop.step([2.0] * 4)
    assert loop.x[5] == 0.0                      # stopped, not turned back
    loop = LoopStepper(QUANSER, FaultModel(), DT, x0=[0, 0, 0, 0, 0, 1e-3],
                       rig=dataclasses.replace(HW, yaw_viscous=0.05))
    loop.step([2.0] * 4)
    assert loop.x[5] == pytest.approx(1e-3 * math.exp(-0.05 * DT / j_psi), rel=1e-6)


def test_an_encoders_zero_shifts_where_its_counts_fall():
    q = HW.angle_step
    s = Sensors(dataclasses.replace(HW, encoder_offset=(0.4, 0.0, -0.4)), DT)
    got = s.encoder([0.15 * q, 0.15 * q, -0.15 * q], 0)
    np.testing.assert_allclose(got, [q, 0.0, -q])
    assert list(Sensors(HW, DT).encoder([0.15 * q, 0.15 * q, -0.15 * q], 0)) == [0.0, 0.0, 0.0]

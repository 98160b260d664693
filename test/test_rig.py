"""The hardware rig's stages against their analytic answers, and the rig in the one stepper."""

import dataclasses
import math

import numpy as np
import pytest

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.rig import Actuators, command_volts, model_with_limit, rate_response
from hover_afsmc.core.rig import RigParams, Sensors
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.simulator import simulate, simulate_many
from hover_afsmc.core.stepper import LoopStepper

HW = RigParams(rig='hardware')
DT = 0.001


def test_one_encoder_count_is_2pi_over_8192_and_angles_fall_on_it():
    s = Sensors(HW, DT)
    q = 2 * math.pi / 8192
    assert HW.angle_step == q and math.degrees(q) == pytest.approx(0.0439, abs=1e-4)
    rng = np.random.default_rng(1)
    for angle in rng.uniform(-0.5, 0.5, 200):
        (got,) = s.encoder([angle], 0)
        assert abs(got - angle) <= q / 2 + 1e-15
        assert abs(got / q - round(got / q)) < 1e-9
    assert Sensors(dataclasses.replace(HW, encoder_counts=0), DT).encoder([0.123], 0)[0] == 0.123


def test_the_amplifier_clips_at_24_volts_after_the_dac():
    a = Actuators(dataclasses.replace(HW, motor_tau=0.0), DT)
    f = a.forces([100.0, -100.0, 10.0, -23.9])
    np.testing.assert_allclose(f, np.array([24.0, -24.0, 10.0, -23.9]) * 0.1188)
    assert HW.volt_limit == 24.0 and 24.0 * 0.1188 == pytest.approx(2.851, abs=1e-3)
    # A DAC of +-5 V behind a gain of 3 gives 15 V at most, whatever the amplifier allows.
    assert dataclasses.replace(HW, dac_limit=5.0).volt_limit == 15.0


def test_the_motor_lag_reaches_63_percent_of_a_step_at_tau():
    tau = 0.02
    a = Actuators(dataclasses.replace(HW, motor_tau=tau), DT)
    # The motors start at the bias (2 V): a 1 V step above it.
    out = [a.forces([3.0] * 4)[0] / 0.1188 - 2.0 for _ in range(int(round(tau / DT)))]
    assert out[-1] == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)
    assert out[0] == pytest.approx(1.0 - math.exp(-DT / tau), rel=1e-9)
    assert all(b > a for a, b in zip(out, out[1:]))


@pytest.mark.parametrize('kind, cutoff, zeta, ratio', [
    # w^2 / (s^2 + 2 zeta w s + w^2) is -3 dB where (1 - r^2)^2 + (2 zeta r)^2 = 2.
    ('quanser', 20.0, 0.6, math.sqrt(1 - 2 * 0.36 + math.sqrt((1 - 2 * 0.36) ** 2 + 1))),
    ('first_order', 8.0, 0.6, 1.0),          # w / (s + w): -3 dB at w
])
def test_the_rate_filter_has_unit_dc_gain_and_its_minus_3_db_frequency(
        kind, cutoff, zeta, ratio):
    rig = dataclasses.replace(HW, rate_filter=kind, rate_cutoff=cutoff, rate_zeta=zeta)
    assert abs(rate_response(rig, DT, 1e-4)) == pytest.approx(1.0, abs=1e-6)
    f = np.linspace(0.5 * cutoff, 2.0 * cutoff, 3001)
    gain = np.abs(rate_response(rig, DT, f))
    f3 = f[np.argmin(np.abs(gain - 1 / math.sqrt(2)))]
    # The held sample adds half a step of delay, not gain: within 1 % of the analog filter.
    assert f3 == pytest.approx(ratio * cutoff, rel=0.01)


def test_the_rate_estimate_of_a_ramp_settles_on_its_slope():
    for kind in ('quanser', 'first_order', 'difference'):
        s = Sensors(dataclasses.replace(HW, rate_filter=kind, encoder_counts=0), DT)
        slope = 0.3
        for k in range(2000):
            y = s.measure([slope * k * DT, 0, 0, 0, 0, 0], k)
        assert y[1] == pytest.approx(slope, rel=1e-6), kind


def test_a_computation_delay_applies_each_command_one_step_later():
    delayed = LoopStepper(HoverPlant(), FaultModel(), DT,
                          rig=dataclasses.replace(RigParams(), compute_delay=True))
    commands = [np.array([0.1, 0.2, 0.3, 0.4]) * (k + 1) for k in range(5)]
    applied = [delayed.step(u) for u in commands]
    np.testing.assert_array_equal(applied[0], np.zeros(4))
    for k in range(1, 5):
        np.testing.assert_array_equal(applied[k], commands[k - 1])


def test_the_output_stage_in_volts_and_the_limit_the_controller_knows():
    # About the 2 V bias; the nearer side of the limit, 24 - 2 V, is the force limit.
    np.testing.assert_allclose(command_volts([1.188, -0.1188, 0, 0], HW), [12.0, 1.0, 2, 2])
    np.testing.assert_allclose(command_volts([1.188, -0.1188, 0, 0], dataclasses.replace(
        HW, bias_voltage=0.0)), [10.0, -1.0, 0, 0])
    model = model_with_limit(PlantParams(), HW)
    assert model.input_limit == pytest.approx(22.0 * 0.1188)
    assert model_with_limit(PlantParams(input_limit=1.0), HW).input_limit == 1.0
    assert model_with_limit(PlantParams(), RigParams()) == PlantParams()


def _hw(*over):
    return resolve('lip_u2', overrides=[parse_override('rig:=hardware'),
                                        parse_override('duration:=3.0')]
                   + [parse_override(o) for o in over]).scenario


def test_the_hardware_rig_runs_the_chain_offline():
    sc = _hw('plant_sim:sensor_noise:=0.0005', 'plant_sim:noise_seed:=7')
    tr = simulate(sc, 'afsmc')
    assert tr.y is not None and not np.array_equal(tr.y, tr.x)
    q = 2 * math.pi / 8192
    assert np.allclose(tr.y[:, 0::2] / q, np.round(tr.y[:, 0::2] / q), atol=1e-6)
    assert np.abs(tr.f).max() <= 24.0 * 0.1188 + 1e-12      # the amplifier's clip
    # The same seed gives the same noise; another seed other noise; the batch agrees.
    again = simulate(sc, 'afsmc')
    np.testing.assert_array_equal(again.x, tr.x)
    other = simulate(_hw('plant_sim:sensor_noise:=0.0005', 'plant_sim:noise_seed:=8'), 'afsmc')
    assert not np.array_equal(other.y, tr.y)
    other_sc = _hw('plant_sim:sensor_noise:=0.0005', 'plant_sim:noise_seed:=8')
    batch, batch_other = simulate_many([(sc, 'afsmc'), (other_sc, 'afsmc')])
    np.testing.assert_allclose(batch.x, tr.x, rtol=0, atol=1e-9)   # one seed per row
    np.testing.assert_allclose(batch_other.x, other.x, rtol=0, atol=1e-9)


def test_the_ideal_rig_is_the_papers_loop_unchanged():
    sc = resolve('loe_u2').scenario
    assert sc.rig == RigParams() and not sc.rig.hardware
    assert simulate(dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, duration=1.0)),
                    'afsmc').y is None


def test_the_rig_is_one_for_the_loop_and_a_bad_stage_is_one_line(tmp_path):
    c = resolve('normal', overrides=[parse_override('rig:=hardware')])
    loop = ('plant_sim', 'afsmc_controller', 'lqr_controller')
    assert {c.parameters[n]['rig'] for n in loop} == {'hardware'}
    with pytest.raises(ConfigError, match='afsmc_controller has rig'):
        resolve('normal', overrides=[parse_override('afsmc_controller:rig:=hardware')])
    with pytest.raises(ConfigError, match='motor_tau must be <= 1'):
        resolve('normal', overrides=[parse_override('plant_sim:motor_tau:=5.0')])
    sc = tmp_path / 'hw.yaml'
    sc.write_text('name: hw\nrig: hardware\nrig_overrides: {motor_tau: 0.02, '
                  'rate_filter: difference}\n')
    r = resolve(sc).scenario.rig
    assert r.hardware and r.motor_tau == 0.02 and r.rate_filter == 'difference'
    sc.write_text('name: hw\nrig_overrides: {encoder_counts: -1}\n')
    with pytest.raises(ConfigError, match=f'{sc}: .*encoder_counts must be >= 0'):
        resolve(sc)
    # A check across stages that a parameter file fails names that file, not the scenario.
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/plant_sim:\n  ros__parameters:\n    rig: hardware\n'
                   '    thrust_map: physical\n    deadband_voltage: 2.5\n')
    with pytest.raises(ConfigError, match=f'^{bad}: thrust_map: physical has slope 0 N/V'):
        resolve('normal', [bad])
    sc.write_text('name: hw\nrig: hardware\nrig_overrides: {bias_voltage: 3.0}\n')
    assert resolve(sc, [bad]).scenario.rig.bias_voltage == 3.0      # the scenario mends it

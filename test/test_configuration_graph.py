"""What a user sets reaches the node that uses it: checked in the bag, through the real graph.

A parameter file, a scenario and ``-p`` overrides, each for a plant value
(``input_limit``), a controller value (AFSMC's ``eta``) and a reference value (roll's
amplitude), through ``run_experiment`` in separate processes over DDS.  The bag is compared
with the offline simulator on the same resolved configuration (bit for bit, in lockstep) and
with what the defaults would give, so that a value that never reached its node fails.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.core.simulator import simulate
from hover_afsmc.recording.bag import bag_info, read_metadata
from hover_afsmc.testing.probe import fresh_domain

pytestmark = pytest.mark.graph

DURATION = 10.5          # across the fault at 10 s


def _run(tmp_path, args):
    out = tmp_path / 'runs'
    cmd = [sys.executable, '-m', 'hover_afsmc.cli.run_experiment', '--scenario', 'loe_u2',
           '--controller', 'afsmc', '--duration', str(DURATION), '--out', str(out), '--quiet',
           '--domain-id', str(fresh_domain()), *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.mark.parametrize('layout', ['--per-node', '--composed'])
def test_file_scenario_and_override_reach_their_nodes_and_the_record(tmp_path, layout):
    mine = tmp_path / 'limited.yaml'
    mine.write_text(yaml.safe_dump({
        '/**/plant_sim': {'ros__parameters': {'input_limit': 2.0}},
        '/**/reference_generator': {'ros__parameters': {'amplitude': [3.0, 2.0, 0.0]}}}))
    over = ['-p', 'afsmc_controller:eta:=40.0']
    out = _run(tmp_path, ['--params-file', str(mine), *over, layout])
    run = load_run(out / 'loe_u2_afsmc')
    tr = run.trajectory
    # The plant's limit: no force beyond 2 N was applied, and the run needed more.
    assert np.abs(tr.f).max() <= 2.0 and np.abs(tr.u).max() > 2.0
    # The reference's amplitude: roll steps to +-3 deg.
    assert math.degrees(np.abs(tr.ref[:, 0]).max()) == pytest.approx(3.0)
    # Everything, the controller's eta included: the offline run of the same configuration.
    config = resolve('loe_u2', [mine], [parse_override(over[1]),
                                        parse_override(f'plant_sim:duration:={DURATION}')])
    off = simulate(config.scenario, 'afsmc')
    np.testing.assert_array_equal(tr.x, off.x)
    np.testing.assert_array_equal(tr.u, off.u)
    default_eta = resolve('loe_u2', [mine], [parse_override(f'duration:={DURATION}')])
    assert default_eta.scenario.afsmc.eta == 20.0
    assert not np.array_equal(simulate(default_eta.scenario, 'afsmc').u, tr.u)
    # The record says what ran: context.json and the bag's metadata.
    context = json.loads((out / 'logs' / 'loe_u2' / 'context.json').read_text())
    assert context['parameters']['plant_sim']['input_limit'] == 2.0
    assert context['parameters']['afsmc_controller']['eta'] == 40.0
    assert context['sources']['params_files'] == [str(mine)]
    meta = read_metadata(out / 'loe_u2_afsmc')['hover_afsmc']
    params = json.loads(meta['parameters'])
    assert params['plant_sim']['input_limit'] == 2.0
    assert params['reference_generator']['amplitude'] == [3.0, 2.0, 0.0]
    assert params['afsmc_controller']['eta'] == 40.0
    assert bag_info(out / 'loe_u2_afsmc')['custom_data']['recorder']
    # The file every node read is the one written beside the logs.
    written = yaml.safe_load((out / 'logs' / 'loe_u2' / 'parameters.yaml').read_text())
    assert written['/**/plant_sim']['ros__parameters']['input_limit'] == 2.0

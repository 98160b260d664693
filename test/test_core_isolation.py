"""The core must import and run without rclpy."""

import pathlib
import subprocess
import sys

import pytest

CORE = pathlib.Path(__file__).resolve().parents[1] / 'hover_afsmc' / 'core'


def test_no_core_file_mentions_rclpy():
    offenders = [p.name for p in CORE.rglob('*.py') if 'rclpy' in p.read_text()
                 and 'import rclpy' in p.read_text()]
    assert offenders == []


@pytest.mark.slow
def test_core_imports_and_simulates_without_rclpy():
    code = (
        'import sys\n'
        'sys.modules["rclpy"] = None\n'   # any import of rclpy now raises ImportError
        'import hover_afsmc.core.simulator as s, hover_afsmc.core.metrics\n'
        'import hover_afsmc.core.runconfig as sc\n'
        'from dataclasses import replace\n'
        'scn = sc.load_scenario("normal")\n'
        'scn = replace(scn, sim=replace(scn.sim, duration=0.05))\n'
        'tr = s.simulate(scn, "afsmc")\n'
        'assert len(tr.t) == 50\n'
        'print("ok", [m for m in sys.modules if m.startswith("rcl")])\n'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=CORE.parents[1])
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok ['rclpy']"

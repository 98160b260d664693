"""The user docs name only what exists: executables, launch arguments, controllers, topics."""

import pathlib
import re
import runpy

from hover_afsmc.executables import EXECUTABLES, TOOLS
from hover_afsmc.core.controllers import available_controllers
from hover_afsmc.core.controllers.registry import BUILTIN
from hover_afsmc.interfaces import LOOP_TOPIC_TYPES

#: The controller the docs and examples/ name as the user's own.
EXAMPLE = 'mine'

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = [ROOT / 'README.md'] + sorted((ROOT / 'docs').glob('*.md'))
LAUNCH_ARGS = [a[0] for a in runpy.run_path(str(ROOT / 'launch' / 'hover.launch.py'))
               ['ARGUMENTS']]


def _text():
    return {p.name: p.read_text() for p in DOCS}


def test_every_ros2_run_line_names_an_executable_of_the_package():
    seen = set()
    for name, text in _text().items():
        for exe in re.findall(r'ros2 run hover_afsmc (\w+)', text):
            assert exe in EXECUTABLES, (name, exe)
            seen.add(exe)
    assert {'plant_sim', 'afsmc_controller', 'reference_generator', 'hover_params'} <= seen


def test_the_readme_lists_every_tool_and_every_launch_argument():
    readme = (ROOT / 'README.md').read_text()
    tools = re.search(r'the tools are in `\.venv/bin/` \(([^)]*)\)', readme).group(1)
    assert set(re.findall(r'`(\w+)`', tools)) == set(TOOLS) - {'paper_demo', 'paper_offline'}
    args = re.search(r'Launch arguments \(.*?--show-args`\):(.*?)\n\n', readme, re.S).group(1)
    # The argument names are the backticked words before their parenthesis or comma.
    named = set(re.findall(r'`(\w+)`\s*\(', args))
    assert named == set(LAUNCH_ARGS), (named, LAUNCH_ARGS)
    controllers = re.search(r'`controller`\s*\(([^)]*)\)', args).group(1)
    assert sorted(re.findall(r'`(\w+)`', controllers)) == sorted(tuple(BUILTIN) + ('both',))


def test_every_launch_argument_in_the_docs_exists():
    for name, text in _text().items():
        for line in re.findall(r'ros2 launch hover_afsmc hover\.launch\.py[^\n`]*', text):
            for arg in re.findall(r'(\w+):=', line):
                assert arg in LAUNCH_ARGS, (name, line, arg)


def test_every_controller_named_in_a_command_exists():
    for name, text in _text().items():
        named = re.findall(r'--controller[ =](\w+)', text)
        for c in named + re.findall(r'controller:=(\w+)', text):
            assert c in available_controllers() + ('both', EXAMPLE), (name, c)


def test_the_readme_topic_table_is_the_loop_topics():
    readme = (ROOT / 'README.md').read_text()
    table = re.search(r'\| topic \| type \| content \|\n\|---.*?\n((?:\|.*\n)+)', readme).group(1)
    row = re.compile(r'^\| `(\w+)` \| ([\w/]+) \|', re.M)
    rows = {m.group(1): m.group(2) for m in row.finditer(table)}
    loop = {k: v.replace('/msg/', '/') for k, v in LOOP_TOPIC_TYPES.items()}
    assert {k: v for k, v in rows.items() if k in loop} == loop
    assert set(rows) - set(loop) == {'record_progress'}

"""The docs say only what is so: executables, launch arguments, controllers, topics, files.

The user docs (README, docs/) name only what exists; the README stays an entry point of
at most :data:`README_LINES` lines; what docs/design.md and the docstrings say of where a
table lives, where the configuration is found and what is installed holds.
"""

import pathlib
import re
import runpy
import sys
import types

from hover_afsmc.core import config
from hover_afsmc.executables import EXECUTABLES, TOOLS
from hover_afsmc.core.controllers import available_controllers
from hover_afsmc.core.controllers.registry import BUILTIN
from hover_afsmc.interfaces import LOOP_TOPIC_TYPES

#: The controller the docs and examples/ name as the user's own.
EXAMPLE = 'mine'

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'hover_afsmc'
#: The README says what the package is, how to install and run it, and its interfaces;
#: the depth is in docs/.
README_LINES = 250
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


def test_the_readme_is_an_entry_point_and_links_the_docs():
    readme = (ROOT / 'README.md').read_text()
    assert len(readme.splitlines()) <= README_LINES
    linked = set(re.findall(r'\]\((docs/[\w.-]+\.md)\)', readme))
    assert linked == {f'docs/{p.name}' for p in (ROOT / 'docs').glob('*.md')}


def _layout_entry(design, name):
    """The text of ``name``'s entry in design.md's layout, its continuation lines included."""
    lines = design.splitlines()
    i = next(i for i, line in enumerate(lines) if line.lstrip().startswith(name + ' '))
    column = len(lines[i]) - len(lines[i].lstrip()) + len(name) + 1
    entry = [lines[i]]
    for line in lines[i + 1:]:
        if len(line) - len(line.lstrip()) < column:
            break
        entry.append(line)
    return ' '.join(entry)


def test_design_and_node_params_name_every_home_of_a_parameter_table():
    """node_params.py holds the loop's tables; every other module with one is named."""
    homes = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob('*.py')
             if 'NodeParam(' in p.read_text()}
    others = homes - {'core/node_params.py'}
    assert 'core/node_params.py' in homes and others
    entry = _layout_entry((ROOT / 'docs' / 'design.md').read_text(), 'node_params.py')
    docstring = (PACKAGE / 'core' / 'node_params.py').read_text().split('"""')[1]
    for home in others:
        module = 'hover_afsmc.' + home[:-3].replace('/', '.')
        assert home in entry, (home, entry)
        assert module in docstring, (module, docstring)
    assert 'every node' not in entry and 'every node' not in docstring.splitlines()[0]


def test_config_dir_searches_in_the_order_its_docstring_gives(tmp_path, monkeypatch):
    doc = ' '.join(config.config_dir.__doc__.split())
    where = [doc.index(w) for w in ('$HOVER_AFSMC_CONFIG', 'the source tree',
                                    'the installed share directory')]
    assert where == sorted(where), doc
    # An installed package, as a colcon workspace has it, in the environment.
    prefix = tmp_path / 'install'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'hover_afsmc').write_text('')
    share = prefix / 'share' / 'hover_afsmc' / 'config'
    share.mkdir(parents=True)
    (share / 'hover.yaml').write_text('{}\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    monkeypatch.delenv('HOVER_AFSMC_CONFIG', raising=False)
    assert config.config_dir() == ROOT / 'config'        # the source tree first
    # The same module outside a source tree (an installed copy): the share directory.
    monkeypatch.setattr(config, '__file__', str(tmp_path / 'lib' / 'hover_afsmc' / 'core'
                                                / 'config.py'))
    assert config.config_dir() == share
    monkeypatch.setenv('HOVER_AFSMC_CONFIG', str(tmp_path / 'mine'))
    assert config.config_dir() == tmp_path / 'mine'      # the variable before both


def _data_files(monkeypatch):
    """setup.py's data_files: {share/... directory: [source files]}."""
    seen = {}
    # setup.py as setuptools runs it, with setup() only recording what it is given.
    fake = types.ModuleType('setuptools')
    fake.setup, fake.find_packages = (lambda **kw: seen.update(kw)), (lambda **kw: [])
    monkeypatch.setitem(sys.modules, 'setuptools', fake)
    runpy.run_path(str(ROOT / 'setup.py'))
    return {d: sorted(files) for d, files in seen['data_files']}


def test_every_config_file_and_so_every_shipped_campaign_is_installed(monkeypatch):
    installed = _data_files(monkeypatch)
    files = [p.relative_to(ROOT) for p in sorted((ROOT / 'config').rglob('*'))
             if p.is_file()]
    for f in files:
        assert f.as_posix() in installed.get(f'share/hover_afsmc/{f.parent.as_posix()}', []), f
    # The campaigns the docs run by name are shipped files, so installed ones.
    named = {n for text in _text().values()
             for n in re.findall(r'campaign (?:run|check) ([\w-]+)(?=\s)', text)}
    assert 'parameter_mismatch' in named
    for name in named:
        assert (ROOT / 'config' / 'campaigns' / f'{name}.yaml').is_file(), name

"""Ament-style lint: flake8 (99 columns, single quotes), pep257 docstrings, and mypy.

And no file of the tree keeps a merge's conflict markers, and no import hides in a
function without saying why.
"""

import ast
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
TARGETS = [str(ROOT / p) for p in ('hover_afsmc', 'test', 'bench', 'launch', 'examples',
                                   'setup.py') if (ROOT / p).exists()]


def _tool(module):
    try:
        __import__(module)
    except ImportError:
        pytest.skip(f'{module} is not installed')


@pytest.mark.slow
def test_flake8():
    _tool('flake8')
    _tool('flake8_quotes')
    r = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(ROOT / 'setup.cfg'),
                        *TARGETS], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.slow
def test_pep257():
    _tool('pydocstyle')
    r = subprocess.run([sys.executable, '-m', 'pydocstyle', '--config',
                        str(ROOT / 'setup.cfg'), *TARGETS], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.slow
def test_mypy():
    _tool('mypy')
    r = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'setup.cfg')],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


#: A side's marker as git writes it: seven signs, a space and the side's name (HEAD, a
#: branch, a commit).  No underline can look so: an RST underline is the sign alone.
SIDE = re.compile(r'^(<{7}|\|{7}|>{7}) \S')
BARE = re.compile(r'^(<{7}|={7}|>{7})$')


def conflict_markers(text):
    """Return the 1-based numbers of the lines that are conflict markers in ``text``.

    A named side marker (``<<<<<<< HEAD``, ``||||||| base``, ``>>>>>>> branch``) is one
    anywhere.  The bare lines ``<<<<<<<``, ``=======`` and ``>>>>>>>`` are one only in
    that order (what a merge leaves), so that a reStructuredText heading underlined with
    seven signs is not.
    """
    lines = text.splitlines()
    found = [i + 1 for i, line in enumerate(lines) if SIDE.match(line)]
    opened = separated = None
    for i, line in enumerate(lines):
        m = BARE.match(line) or SIDE.match(line)
        sign = m.group(1)[0] if m else None
        if sign == '<':
            opened, separated = i, None
        elif sign == '=' and opened is not None:
            separated = i
        elif sign == '>' and separated is not None:
            found += [opened + 1, separated + 1, i + 1]
            opened = separated = None
    return sorted(set(found))


def _tracked_files():
    """The files git tracks; every file of the tree outside the build outputs without git."""
    r = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True)
    if r.returncode == 0:
        return [ROOT / f for f in r.stdout.decode().split('\0') if f]
    skip = {'.venv', 'build', 'install', 'log', 'runs', '.git', '__pycache__', 'node_modules'}
    return [p for p in ROOT.rglob('*') if p.is_file()
            and not skip & set(p.relative_to(ROOT).parts)]


@pytest.mark.slow
def test_no_file_keeps_a_conflict_marker():
    files = _tracked_files()
    assert any(f.name == 'CHANGELOG.rst' for f in files)
    bad = {}
    for path in files:
        data = path.read_bytes() if path.is_file() else b''
        if b'\0' in data:               # a binary file has no lines to resolve
            continue
        lines = conflict_markers(data.decode('utf-8', errors='replace'))
        if lines:
            bad[str(path.relative_to(ROOT))] = lines
    assert not bad, f'conflict markers (file: lines): {bad}'


def test_the_marker_check_finds_a_merge_and_spares_headings():
    merge = ('intro\n<<<<<<< HEAD\nours\n=======\ntheirs\n>>>>>>> topic\nend\n')
    assert conflict_markers(merge) == [2, 4, 6]
    diff3 = 'a\n<<<<<<< HEAD\nx\n||||||| base\ny\n=======\nz\n>>>>>>> b\n'
    assert conflict_markers(diff3) == [2, 4, 6, 8]
    assert conflict_markers('<<<<<<<\na\n=======\nb\n>>>>>>>\n') == [1, 3, 5]
    # One side left behind after a hand merge.
    assert conflict_markers('fixed\n>>>>>>> 1a2b3c4 (a commit)\n') == [2]
    headings = ('Unreleased\n=======\n\nChanges\n=======\n\n'
                'Title12\n>>>>>>>\n\nTitle34\n<<<<<<<\n\n=======\nOverline\n=======\n')
    assert conflict_markers(headings) == []


#: What an import inside a function says on its line: why it is not at the module's top.
#: heavy: a large optional dependency (dask, pyarrow, matplotlib); optional: one that may
#: be absent (foxglove, numba, the ament index); cost: a measured price for the callers
#: that do not need it; cycle: an import circle it breaks.
REASON = re.compile(r'#\s*(heavy|optional|cost|cycle):\s*\S')


def unexplained_imports(source):
    """Return the 1-based lines of the imports inside a function without a reason comment.

    A module's imports belong at its top, where they say what it depends on.  One inside a
    function (or a method) is kept only with ``# heavy: ...``, ``# optional: ...``,
    ``# cost: ...`` or ``# cycle: ...`` on one of its lines.
    """
    lines = source.splitlines()
    found = set()
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                span = lines[node.lineno - 1:(node.end_lineno or node.lineno)]
                if not any(REASON.search(line) for line in span):
                    found.add(node.lineno)
    return sorted(found)


def test_imports_inside_functions_say_why():
    bad = {}
    for path in sorted([*(ROOT / 'hover_afsmc').rglob('*.py'), *(ROOT / 'launch').glob('*.py')]):
        lines = unexplained_imports(path.read_text())
        if lines:
            bad[str(path.relative_to(ROOT))] = lines
    assert not bad, ('imports inside functions without a "# heavy|optional|cost|cycle: why" '
                     f'comment (file: lines); move them to the top: {bad}')


def test_the_import_check_finds_a_bare_import_and_spares_a_reason():
    src = ('import os\n\n\ndef f():\n    import json\n    return json\n\n\n'
           'class A:\n    def g(self):\n        from x import (a,\n'
           '                       b)  # heavy: x only here\n        import y  # why not\n')
    assert unexplained_imports(src) == [5, 13]

"""Print requirements/run.txt: the pins of requirements/lock.txt that run.in's tree needs.

``make demo`` installs run.txt, ``make setup`` the whole lock.  The tree is read from the
distributions installed in the running environment (a venv of the whole lock, as ``make
setup`` makes), with each requirement's markers and extras, so no index is asked::

    .venv/bin/python requirements/closure.py > requirements/run.txt
"""

import importlib.metadata
import pathlib
import sys
from typing import Dict, List, Set, Tuple

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

HERE = pathlib.Path(__file__).resolve().parent
HEADER = ('# What make demo installs: the part of requirements/lock.txt that requirements/run.in\n'
          '# needs (CPython 3.11, x86_64).  Made by requirements/closure.py.\n')


def pins(path: pathlib.Path) -> Dict[str, str]:
    """Return {canonical name: its ``name==version`` line} of a pinned requirements file."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split('#')[0].strip()
        if '==' in line and not line.startswith('-'):
            out[canonicalize_name(Requirement(line).name)] = line
    return out


def direct(path: pathlib.Path) -> List[Requirement]:
    """Return the requirements of a ``.in`` file (no ``-r`` lines in run.in)."""
    lines = [line.split('#')[0].strip() for line in path.read_text().splitlines()]
    return [Requirement(line) for line in lines if line and not line.startswith('-')]


def tree(roots: List[Requirement]) -> Set[str]:
    """Return the canonical names of ``roots`` and of all they require, as installed here."""
    installed = {canonicalize_name(d.metadata['Name']): d
                 for d in importlib.metadata.distributions()}
    seen: Set[Tuple[str, Tuple[str, ...]]] = set()
    todo = list(roots)
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        key = (name, tuple(sorted(req.extras)))
        if key in seen:
            continue
        seen.add(key)
        if name not in installed:
            raise SystemExit(f'closure: {req.name} is not installed here: run make setup first')
        for text in installed[name].requires or []:
            sub = Requirement(text)
            # A requirement counts under the extras asked for (none: the empty extra).
            if sub.marker is None or any(sub.marker.evaluate({'extra': e})
                                         for e in (req.extras or {''})):
                todo.append(sub)
    return {name for name, _ in seen}


def run_txt() -> str:
    """Return the text of requirements/run.txt."""
    lock = pins(HERE / 'lock.txt')
    names = tree(direct(HERE / 'run.in'))
    missing = sorted(names - set(lock))
    if missing:
        raise SystemExit(f'closure: not in requirements/lock.txt: {", ".join(missing)}')
    return HEADER + ''.join(f'{lock[n]}\n' for n in sorted(names, key=str.lower))


if __name__ == '__main__':
    sys.stdout.write(run_txt())

"""What made a report: the code's revision, the packages, NumPy's BLAS, the machine."""

import importlib.metadata
import os
import platform
import sys
from typing import Any, Dict, List

import numpy as np

from hover_afsmc.analysis.tables import header, row
from hover_afsmc.core import kernels
from hover_afsmc.revision import source_revision, uncommitted_changes

#: The distributions whose versions a report records (those installed).
DISTRIBUTIONS = ('hover_afsmc', 'numpy', 'scipy', 'matplotlib', 'mcap', 'rosbags', 'rclpy')


def blas() -> str:
    """Return NumPy's BLAS and LAPACK as its build configuration names them."""
    try:
        show: Any = getattr(np, 'show_config')
        deps = show(mode='dicts')['Build Dependencies']
        parts = []
        for kind in ('blas', 'lapack'):
            d = deps.get(kind, {})
            parts.append(f'{kind} {d.get("name", "?")} {d.get("version", "")}'.strip())
        cfg = deps.get('blas', {}).get('openblas configuration', '')
        return '; '.join(parts) + (f' ({cfg})' if cfg else '')
    except Exception:   # noqa: B902 - NumPy before 2 has no mode='dicts'
        return 'unknown'


def kernels_line() -> str:
    """Return which path computed (compiled kernels or NumPy), and what loading them cost."""
    if not kernels.ENABLED:
        return 'numpy (no compiled kernels)'
    loaded = sum(kernels.compile_seconds().values())
    return (f'{kernels.path()} (compiled once per machine, cached on disk; {loaded:.2f} s '
            'to compile or load in this process)')


def provenance() -> Dict[str, str]:
    """Return what a report was made with: commit, versions, BLAS, platform."""
    rev = source_revision()
    dirty = uncommitted_changes() if rev else False
    info = {'commit': (rev or 'unknown (not a git checkout)')
            + (' with uncommitted changes' if dirty else '')}
    for dist in DISTRIBUTIONS:
        try:
            info[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            info[dist] = 'not installed'
    info['numpy BLAS'] = blas()
    info['kernels'] = kernels_line()
    info['python'] = f'{platform.python_implementation()} {sys.version.split()[0]}'
    info['platform'] = platform.platform()
    info['CPUs'] = str(os.cpu_count())
    return info


def markdown(info: Dict[str, str]) -> str:
    """Format :func:`provenance` as a two-column Markdown table."""
    lines: List[str] = header(['what', 'value'])
    lines += [row([k, v]) for k, v in info.items()]
    return '\n'.join(lines)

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


def blas_build() -> Dict[str, Any]:
    """Return NumPy's BLAS and LAPACK as its build configuration names them (a record)."""
    try:
        show: Any = getattr(np, 'show_config')
        deps = show(mode='dicts')['Build Dependencies']
        return {k: {f: deps[k].get(f) for f in ('name', 'version', 'openblas configuration')
                    if deps[k].get(f) is not None} for k in ('blas', 'lapack') if k in deps}
    except Exception as exc:   # noqa: B902 - only a record (NumPy before 2: no mode='dicts')
        return {'error': str(exc)}


def blas() -> str:
    """Return :func:`blas_build` in a line: ``blas NAME VERSION; lapack NAME VERSION (CONFIG)``."""
    info = blas_build()
    if not info or 'error' in info:
        return 'unknown'
    parts = [f'{k} {info.get(k, {}).get("name", "?")} {info.get(k, {}).get("version", "")}'
             .strip() for k in ('blas', 'lapack')]
    cfg = info.get('blas', {}).get('openblas configuration', '')
    return '; '.join(parts) + (f' ({cfg})' if cfg else '')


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

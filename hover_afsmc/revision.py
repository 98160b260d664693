"""The git revision of the package's source: what a bag, a report and a campaign record.

No ROS and nothing of the package: the recording, the analysis and the campaign share it.
Outside a git checkout (an installed wheel) there is no revision, and nothing fails.
"""

import pathlib
import subprocess


def _git(*args: str) -> str:
    """Return git's output for ``args`` in the package's source tree; '' if git fails."""
    try:
        out = subprocess.run(['git', *args], capture_output=True, text=True, timeout=5,
                             cwd=pathlib.Path(__file__).resolve().parent)
        return out.stdout.strip() if out.returncode == 0 else ''
    except (OSError, subprocess.SubprocessError):
        return ''


def source_revision() -> str:
    """Return the git revision (commit) of the package source, or '' outside a checkout."""
    return _git('rev-parse', 'HEAD')


def uncommitted_changes() -> bool:
    """Return whether a tracked file of the source differs from its revision."""
    return bool(_git('status', '--porcelain', '--untracked-files=no'))


__all__ = ['source_revision', 'uncommitted_changes']

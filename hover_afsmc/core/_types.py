"""Aliases used in the package's type annotations, and the small answer of a poll."""

import os
from typing import NamedTuple, Optional, Union

#: A file-system path as the functions take it: a str or any path-like of str.
StrPath = Union[str, 'os.PathLike[str]']


class Decision(NamedTuple):
    """What a poll answers (a start gate, a drain, a recorder's hold): act now, a line to log."""

    go: bool
    say: Optional[str] = None

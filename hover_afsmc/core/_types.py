"""Aliases used in the package's type annotations; nothing here runs."""

import os
from typing import Union

#: A file-system path as the functions take it: a str or any path-like of str.
StrPath = Union[str, 'os.PathLike[str]']

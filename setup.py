"""Build script of the ament_python package hover_afsmc."""

from glob import glob
from pathlib import Path
import re
from runpy import run_path

from setuptools import find_packages, setup

PACKAGE = 'hover_afsmc'
HERE = Path(__file__).resolve().parent
#: The version is package.xml's (hover_afsmc.__version__ is tested to agree).
VERSION = re.search(r'<version>([^<]+)</version>', (HERE / 'package.xml').read_text()).group(1)

#: One console script per executable (``ros2 run hover_afsmc NAME``): the package's own table.
EXECUTABLES = run_path(str(HERE / PACKAGE / 'executables.py'))['EXECUTABLES']


def tree_data_files(folder):
    """Every file under ``folder`` (hidden ones aside), grouped by its directory under share/.

    Derived from the tree, so that a new folder of config/ is installed without an edit
    here: a folder cannot be left out of the install.
    """
    groups = {}
    for path in sorted((HERE / folder).rglob('*')):
        rel = path.relative_to(HERE)
        if path.is_file() and not any(part.startswith('.') or part == '__pycache__'
                                      for part in rel.parts):
            groups.setdefault(f'share/{PACKAGE}/{rel.parent.as_posix()}', []).append(
                rel.as_posix())
    return sorted(groups.items())


setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        *tree_data_files('config'),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hover_afsmc developers',
    maintainer_email='hover_afsmc@example.com',
    description='The Quanser 3-DOF Hover loop with AFSMC and LQR as ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)

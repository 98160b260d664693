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

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*.yaml')),
        (f'share/{PACKAGE}/config/foxglove', glob('config/foxglove/*.json')),
        (f'share/{PACKAGE}/config/rigs', glob('config/rigs/*.yaml')),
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

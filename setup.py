"""Build script of the ament_python package hover_afsmc."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hover_afsmc'

#: One console script per executable: ``ros2 run hover_afsmc NAME``.
EXECUTABLES = {
    'plant_sim': 'hover_afsmc.nodes.plant_sim:main',
    'afsmc_controller': 'hover_afsmc.nodes.controller_node:afsmc_main',
    'lqr_controller': 'hover_afsmc.nodes.controller_node:lqr_main',
    'reference_generator': 'hover_afsmc.nodes.reference_generator:main',
    'mcap_recorder': 'hover_afsmc.nodes.mcap_recorder:main',
    'hover_loop': 'hover_afsmc.nodes.composed_loop:main',
    'run_experiment': 'hover_afsmc.cli.run_experiment:main',
    'compare_runs': 'hover_afsmc.cli.compare_runs:main',
    'bag_replay': 'hover_afsmc.cli.bag_replay:main',
    'bag_recover': 'hover_afsmc.cli.bag_recover:main',
    'fault_sweep': 'hover_afsmc.cli.fault_sweep:main',
    'paper_demo': 'hover_afsmc.cli.paper_demo:main',
    'simulate': 'hover_afsmc.cli.simulate:main',
    'paper_offline': 'hover_afsmc.cli.paper_offline:main',
    'hover_fault': 'hover_afsmc.cli.fault_client:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*.yaml')),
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

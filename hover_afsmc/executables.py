"""The package's executables: one console script each, ``ros2 run hover_afsmc NAME``.

Plain data, imported by ``setup.py`` (console scripts), by the graph planner (the
command of each node process) and by the tests, so the three never disagree.
"""

from typing import Dict

#: ROS nodes (``ros2 run``, the launch file): name -> ``module:function``.
NODES: Dict[str, str] = {
    'plant_sim': 'hover_afsmc.nodes.plant_sim:main',
    'controller': 'hover_afsmc.nodes.controller_node:main',
    'afsmc_controller': 'hover_afsmc.nodes.controller_node:afsmc_main',
    'lqr_controller': 'hover_afsmc.nodes.controller_node:lqr_main',
    'lqi_controller': 'hover_afsmc.nodes.controller_node:lqi_main',
    'reference_generator': 'hover_afsmc.nodes.reference_generator:main',
    'mcap_recorder': 'hover_afsmc.nodes.mcap_recorder:main',
    'hover_loop': 'hover_afsmc.nodes.hover_loop:main',
    'live_view': 'hover_afsmc.nodes.live_view:main',
}

#: Tools (a user's PATH after ``make setup``, ``ros2 run`` too): name -> ``module:function``.
TOOLS: Dict[str, str] = {
    'run_experiment': 'hover_afsmc.cli.run_experiment:main',
    'compare_runs': 'hover_afsmc.cli.compare_runs:main',
    'bag_replay': 'hover_afsmc.cli.bag_replay:main',
    'bag_recover': 'hover_afsmc.cli.bag_recover:main',
    'fault_sweep': 'hover_afsmc.cli.fault_sweep:main',
    'campaign': 'hover_afsmc.cli.campaign:main',
    'paper_demo': 'hover_afsmc.cli.paper_demo:main',
    'paper_offline': 'hover_afsmc.cli.paper_offline:main',
    'simulate': 'hover_afsmc.cli.simulate:main',
    'hover_fault': 'hover_afsmc.cli.hover_fault:main',
    'hover_params': 'hover_afsmc.cli.hover_params:main',
    'hover_identify': 'hover_afsmc.cli.hover_identify:main',
}

EXECUTABLES: Dict[str, str] = {**NODES, **TOOLS}

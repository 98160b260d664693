"""A node that joins a loop checks its configuration against the plant's, and refuses.

The plant publishes its configuration in the latched ``fault_status``
(:func:`hover_afsmc.ros.diagnostics.loop_config`).  A controller or reference generator
whose timing mode, dt or rig differ from the plant's stops with one line that names the
difference (exit code 2), within a second of meeting the plant: the loop would not close,
or would close on the wrong units.  A different scenario label only gets a warning.
"""

from typing import Dict, Optional

from hover_afsmc.ros.diagnostics import config_mismatch, loop_config
from hover_afsmc.ros.runtime import NodeExit, RUNTIME


class LoopCheck:
    """Call with each fault_status message; the node stops on a mismatch."""

    def __init__(self, node, own: Dict[str, str]) -> None:
        self.node = node
        self.own = own
        self._seen = None

    def __call__(self, msg) -> bool:
        """Check the plant's configuration; False (and the node stops) if it differs."""
        plant = loop_config(msg)
        if plant is None or plant == self._seen:
            return True
        self._seen = plant
        why = config_mismatch(self.own, plant)
        if why is not None:
            self.node.get_logger().error(f'refusing to run in this loop: {why}')
            RUNTIME.stop(NodeExit.BAD_PARAMETER)
            return False
        if self.own.get('scenario', '-') != plant.get('scenario', '-'):
            self.node.get_logger().warning(
                f"the plant runs scenario {plant.get('scenario')!r}, this node's parameters "
                f"were resolved for {self.own.get('scenario')!r}")
        return True


def own_config(params: Dict, rig: Optional[str] = None) -> Dict[str, str]:
    """Return a node's side of the comparison, spelled as the plant spells its own.

    ``rig``: for a node the rig concerns (a controller's output is volts on the hardware).
    """
    own = {'scenario': params.get('scenario') or '-', 'timing_mode': params['timing_mode'],
           'dt': f'{params["dt"]:.9g}'}
    if rig is not None:
        own['rig'] = rig
    return own

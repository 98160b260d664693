"""Attitude controllers behind one interface: AFSMC (20)-(32), LQR (44) and LQI."""

from typing import Any, Dict, Sequence, Tuple, Type, Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.controllers.lqi import LqiController
from hover_afsmc.core.controllers.lqr import LqrController
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.rig import command_volts, model_with_limit, RigParams

#: Controller classes by the name used on the command line, in the YAML (a scenario's
#: key and the ``/**/NAME_controller`` section of config/hover.yaml) and in topics.
CONTROLLERS: Dict[str, Type[Controller[Any]]] = {
    'afsmc': AfsmcController, 'lqi': LqiController, 'lqr': LqrController}

#: The paper's comparison: AFSMC against its LQR baseline, side by side ("both").
PAPER_PAIR: Tuple[str, str] = ('afsmc', 'lqr')


def make_controller(name: str, plant_params: PlantParams, dt: float,
                    params: Any = None, inverse: str = 'right_inverse') -> Controller[Any]:
    """Build the controller called ``name`` (a key of :data:`CONTROLLERS`).

    ``inverse``: how its allocation (19) computes L^- (one of ``allocation.INVERSES``); the
    right inverse by default.
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f'unknown controller {name!r}; choose from '
                         f'{", ".join(sorted(CONTROLLERS))}') from None
    ctrl = cls(plant_params, dt, params)
    if inverse != ctrl.allocator.inverse:
        ctrl.use_inverse(inverse)
    return ctrl


class VoltOutput:
    """A controller behind the hardware rig's output stage: its forces become motor volts.

    ``compute`` returns ``u / K_f`` (V) of the controller's rotor forces u
    (:func:`~hover_afsmc.core.rig.command_volts`); ``forces`` keeps the last u (N).
    """

    def __init__(self, controller: Controller[Any], rig: RigParams) -> None:
        self.controller = controller
        self.rig = rig
        self.forces: npt.NDArray[np.float64] = np.zeros(4)

    @property
    def params(self) -> Any:
        """The controller's design."""
        return self.controller.params

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Reset the controller (its batch shape)."""
        self.controller.reset(batch_shape)

    def compute(self, x: npt.ArrayLike, y_d: npt.ArrayLike, dy_d: npt.ArrayLike
                ) -> npt.NDArray[np.float64]:
        """Return the motor voltages (..., 4) for the state and the reference (V)."""
        self.forces = self.controller.compute(x, y_d, dy_d)
        return command_volts(self.forces, self.rig)


#: A controller as a loop runs it: the core's, or behind the hardware rig's output stage.
LoopController = Union[Controller[Any], VoltOutput]


def make_loop_controller(name: str, model: PlantParams, rig: RigParams, dt: float,
                         params: Any = None, inverse: str = 'right_inverse'
                         ) -> LoopController:
    """Build controller ``name`` as the loop runs it, on its models of the plant and rig.

    On the hardware rig its model of the plant knows the voltage limit as a force limit
    (:func:`~hover_afsmc.core.rig.model_with_limit`) and its output is motor volts.
    ``inverse``: as :func:`make_controller`.
    """
    ctrl = make_controller(name, model_with_limit(model, rig), dt, params, inverse)
    return VoltOutput(ctrl, rig) if rig.hardware else ctrl


__all__ = ['AfsmcController', 'CONTROLLERS', 'Controller', 'LqiController', 'LqrController',
           'LoopController', 'make_controller', 'make_loop_controller', 'VoltOutput']

"""Attitude controllers behind one interface: AFSMC (20)-(32), LQR (44), LQI and yours.

The names are the registry's (:mod:`hover_afsmc.core.controllers.registry`): the built-ins
and every class another package registers under the entry-point group
``hover_afsmc.controllers``.
"""

from typing import Any, Sequence, Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.controllers.lqi import LqiController
from hover_afsmc.core.controllers.lqr import LqrController
from hover_afsmc.core.controllers.registry import available_controllers, BUILTIN
from hover_afsmc.core.controllers.registry import controller_class
from hover_afsmc.core.controllers.registry import design_class, GROUP, PAPER_PAIR
from hover_afsmc.core.controllers.registry import RegistryError
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.rig import command_volts, model_with_limit, RigParams


def make_controller(name: str, plant_params: PlantParams, dt: float,
                    params: Any = None, inverse: str = 'right_inverse') -> Controller[Any]:
    """Build the controller called ``name`` (:func:`~.registry.controller_class`).

    ``inverse``: how its allocation (19) computes L^- (one of ``allocation.INVERSES``); the
    right inverse by default.
    """
    ctrl = controller_class(name)(plant_params, dt, params)
    if inverse != ctrl.allocator.inverse:
        ctrl.use_inverse(inverse)
    return ctrl


class VoltOutput:
    """A controller behind the hardware rig's output stage: its forces become motor volts.

    ``compute`` returns ``V_bias + u / K_f`` (V) of the controller's rotor forces u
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


class ControllerFault(ValueError):
    """A controller raised, or returned forces that are not finite or of the wrong shape."""


class Contained:
    """A registered (not built-in) controller, its misbehaviour turned into one error.

    ``compute`` returns the controller's forces unchanged, or raises :class:`ControllerFault`
    naming the controller and what it did: raised (which exception), returned a shape other
    than the state's batch shape + (4,), or a value that is not finite.  The other
    attributes are the controller's.
    """

    def __init__(self, controller: Controller[Any]) -> None:
        self.controller = controller

    def __getattr__(self, name: str) -> Any:
        if name == 'controller':          # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.controller, name)

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Reset the controller (its batch shape)."""
        self.controller.reset(batch_shape)

    def compute(self, x: npt.ArrayLike, y_d: npt.ArrayLike, dy_d: npt.ArrayLike
                ) -> npt.NDArray[np.float64]:
        """Return the controller's rotor forces (..., 4) (N), checked."""
        name = self.controller.name
        try:
            u = np.asarray(self.controller.compute(x, y_d, dy_d), dtype=float)
        except Exception as exc:      # whatever a user's code raises: one line, its name
            raise ControllerFault(f'controller {name!r} raised {type(exc).__name__}: '
                                  f'{exc}') from None
        want = np.shape(x)[:-1] + (4,)
        if u.shape != want:
            raise ControllerFault(f'controller {name!r} returned forces of shape {u.shape}, '
                                  f'expected {want}')
        if not np.isfinite(u).all():
            raise ControllerFault(f'controller {name!r} returned forces that are not finite '
                                  f'({np.array2string(u.reshape(-1)[:8], precision=3)})')
        return u


#: A controller as a loop runs it: the core's, contained if registered by another package,
#: or behind the hardware rig's output stage.
LoopController = Union[Controller[Any], Contained, VoltOutput]


def make_loop_controller(name: str, model: PlantParams, rig: RigParams, dt: float,
                         params: Any = None, inverse: str = 'right_inverse'
                         ) -> LoopController:
    """Build controller ``name`` as the loop runs it, on its models of the plant and rig.

    On the hardware rig its model of the plant knows the voltage limit as a force limit
    (:func:`~hover_afsmc.core.rig.model_with_limit`) and its output is motor volts.  A
    controller another package registers runs :class:`Contained`.
    ``inverse``: as :func:`make_controller`.
    """
    ctrl: Any = make_controller(name, model_with_limit(model, rig), dt, params, inverse)
    if name not in BUILTIN:
        ctrl = Contained(ctrl)
    return VoltOutput(ctrl, rig) if rig.hardware else ctrl


__all__ = ['AfsmcController', 'available_controllers', 'Contained', 'Controller',
           'controller_class', 'ControllerFault', 'design_class', 'GROUP', 'LqiController',
           'LqrController', 'LoopController', 'make_controller', 'make_loop_controller',
           'PAPER_PAIR', 'RegistryError', 'VoltOutput']

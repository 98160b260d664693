"""Attitude controllers behind one interface: AFSMC (20)-(32), LQR (44) and LQI."""

from typing import Any, Dict, Tuple, Type

from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.controllers.lqi import LqiController
from hover_afsmc.core.controllers.lqr import LqrController
from hover_afsmc.core.params import PlantParams

#: Controller classes by the name used on the command line, in the YAML (a scenario's
#: key and the ``/**/NAME_controller`` section of config/hover.yaml) and in topics.
CONTROLLERS: Dict[str, Type[Controller[Any]]] = {
    'afsmc': AfsmcController, 'lqi': LqiController, 'lqr': LqrController}

#: The paper's comparison: AFSMC against its LQR baseline, side by side ("both").
PAPER_PAIR: Tuple[str, str] = ('afsmc', 'lqr')


def make_controller(name: str, plant_params: PlantParams, dt: float,
                    params: Any = None) -> Controller[Any]:
    """Build the controller called ``name`` (a key of :data:`CONTROLLERS`)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f'unknown controller {name!r}; choose from '
                         f'{", ".join(sorted(CONTROLLERS))}') from None
    return cls(plant_params, dt, params)


__all__ = ['AfsmcController', 'CONTROLLERS', 'Controller', 'LqiController', 'LqrController',
           'make_controller']

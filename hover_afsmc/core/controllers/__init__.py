"""Attitude controllers behind one interface: AFSMC (20)-(32) and LQR (44)."""

from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.controllers.lqr import LqrController

#: Controller classes by the name used on the command line and in the YAML.
CONTROLLERS = {'afsmc': AfsmcController, 'lqr': LqrController}


def make_controller(name, plant_params, dt, params=None):
    """Build the controller called ``name`` ('afsmc' or 'lqr')."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f'unknown controller {name!r}; choose from '
                         f'{", ".join(sorted(CONTROLLERS))}') from None
    return cls(plant_params, dt, params)


__all__ = ['AfsmcController', 'CONTROLLERS', 'Controller', 'LqrController',
           'make_controller']

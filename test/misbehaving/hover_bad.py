"""``bad``: a registered controller that misbehaves on purpose, for the containment tests.

It is the LQR of (44) until step ``at_step``, then does what ``what`` says: raise, return
NaN or the wrong shape, or take ``delay`` s per step.  The directory it lives in holds its
dist-info, so that putting the directory on PYTHONPATH registers it.
"""

from dataclasses import dataclass
import time

import numpy as np

from hover_afsmc.core.controllers.lqr import LqrController
from hover_afsmc.core.params import check_fields, LqrParams, param


@dataclass(frozen=True)
class BadParams(LqrParams):
    """The LQR's design, and how and when to misbehave."""

    what: str = param('not_finite', 'what to do from at_step on',
                      choices=('raise', 'not_finite', 'shape', 'slow'))
    at_step: int = param(300, 'the first step that misbehaves', 'steps', 0, 10**7)
    delay: float = param(0.1, 'slow: the time each step takes', 's', 0.0, 10.0)

    def __post_init__(self) -> None:
        """Validate every value against its range."""
        check_fields(self)


class BadController(LqrController):
    """The LQR, until it misbehaves."""

    name = 'bad'
    params_class = BadParams

    def reset(self, batch_shape=()):
        """Count the steps from zero again."""
        super().reset(batch_shape)
        self.step = 0

    def compute(self, x, y_d, dy_d):
        """Return the LQR's forces, or misbehave from step ``at_step`` on."""
        u = super().compute(x, y_d, dy_d)
        self.step += 1
        p = self.params
        if self.step <= p.at_step:
            return u
        if p.what == 'raise':
            raise RuntimeError('the gain table is empty')
        if p.what == 'shape':
            return u[..., :3]
        if p.what == 'slow':
            time.sleep(p.delay)
            return u
        return np.full_like(u, np.nan)

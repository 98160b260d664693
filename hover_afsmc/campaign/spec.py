"""A campaign as data: its quantities, distributions and samples (the file's schema)."""

from dataclasses import dataclass, fields
import hashlib
import math
from typing import Any, Dict, Optional, Tuple

import numpy as np
from scipy.special import ndtr, ndtri

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import ActuatorFault, FaultMode
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams
from hover_afsmc.core.scenario import Scenario


CAMPAIGN_KEYS: Tuple[str, ...] = ('name', 'description', 'scenario', 'params_files',
                                  'overrides', 'controllers', 'samples', 'seed', 'duration',
                                  'traces', 'trace_dt', 'fault', 'vary')


#: The keys of each distribution besides ``dist`` (required, then optional).
DISTRIBUTIONS: Dict[str, Tuple[Tuple[str, ...], Tuple[str, ...]]] = {
    'uniform': (('low', 'high'), ()),
    'normal': (('mean', 'std', 'low', 'high'), ()),
    'grid': ((), ('values', 'low', 'high', 'n')),
    'choice': (('values',), ()),
    'seed': ((), ()),
}


NAMESPACES: Tuple[str, ...] = ('plant', 'mismatch', 'rig', 'fault')


#: Fault fields a campaign varies (parse_fault's, with the onset as ``at``).
FAULT_FIELDS: Tuple[str, ...] = ('actuator', 'mode', 'effectiveness', 'stuck_at', 'at')


#: The rig fields of a controller's side that a mismatch may scale (numeric).
RIG_MISMATCH_FIELDS: Tuple[str, ...] = tuple(f for f in CONTROLLER_RIG_FIELDS if f != 'rig')


#: Samples in one campaign at most (indices are int64; Parquet rows stay manageable).
MAX_SAMPLES = 100_000_000


#: The largest noise seed (RigParams.noise_seed's range).
MAX_SEED = 2 ** 31 - 1


#: Short names of the fault modes in the results.
MODE_NAMES: Dict[FaultMode, str] = {FaultMode.NONE: 'none',
                                    FaultMode.LOSS_OF_EFFECTIVENESS: 'loe',
                                    FaultMode.LOCK_IN_PLACE: 'lip'}


class CampaignError(ConfigError):
    """A campaign file is wrong; the message is one line naming the file and the key."""


def _numeric_fields(cls: Any) -> Dict[str, type]:
    """Return {name: int or float} of the numeric (not bool, not str) fields of ``cls``."""
    out: Dict[str, type] = {}
    for f in fields(cls):
        default = f.default
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        out[f.name] = type(default)
    return out


PLANT_NUMERIC: Dict[str, type] = _numeric_fields(PlantParams)


RIG_NUMERIC: Dict[str, type] = _numeric_fields(RigParams)


@dataclass(frozen=True)
class Distribution:
    """One varied quantity's distribution (module docstring).

    Attributes
    ----------
    kind : str
        uniform, normal, grid, choice or seed.
    low, high : float
        The bounds (uniform, normal, a grid given by its ends); NaN otherwise.
    mean, std : float
        Of a normal, before truncation; NaN otherwise.
    values : tuple
        The levels of a grid, the values of a choice.

    """

    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan
    values: Tuple[Any, ...] = ()

    @property
    def is_grid(self) -> bool:
        """Tell whether the quantity takes the levels of a grid (cells), not a random draw."""
        return self.kind == 'grid'

    def support(self) -> Tuple[Any, ...]:
        """Return the extreme values the distribution can give (all values of a list)."""
        if self.kind in ('uniform', 'normal'):
            return (self.low, self.high)
        if self.kind == 'seed':
            return (0, MAX_SEED)
        return self.values

    def draw(self, rng: np.random.Generator) -> Any:
        """Draw one value from ``rng`` (not for a grid)."""
        if self.kind == 'uniform':
            return float(rng.uniform(self.low, self.high))
        if self.kind == 'normal':
            a = ndtr((self.low - self.mean) / self.std)
            b = ndtr((self.high - self.mean) / self.std)
            v = self.mean + self.std * float(ndtri(a + (b - a) * rng.uniform()))
            return min(max(v, self.low), self.high)
        if self.kind == 'choice':
            return self.values[int(rng.integers(len(self.values)))]
        if self.kind == 'seed':
            return int(rng.integers(0, MAX_SEED, endpoint=True))
        raise ValueError(f'a {self.kind} is not drawn')

    def describe(self) -> str:
        """Return the distribution in a few words, e.g. ``uniform [0.8, 1.2]``."""
        if self.kind == 'uniform':
            return f'uniform [{self.low:g}, {self.high:g}]'
        if self.kind == 'normal':
            return (f'normal mean {self.mean:g} std {self.std:g}, truncated to '
                    f'[{self.low:g}, {self.high:g}]')
        if self.kind == 'seed':
            return 'a seed per sample'
        vals = ', '.join(f'{v:g}' if isinstance(v, float) else str(v) for v in self.values)
        return f'{self.kind} {{{vals}}}'


@dataclass(frozen=True)
class Quantity:
    """A varied quantity: ``namespace.field`` and its distribution."""

    name: str
    space: str
    field: str
    dist: Distribution


@dataclass(frozen=True)
class Campaign:
    """A campaign file, checked and resolved: everything a worker needs, no file access.

    Attributes
    ----------
    name, description : str
    path : str
        The campaign file.
    text : str
        The file as written (its sha256 names the campaign in the results).
    base : Scenario
        The base scenario, resolved (its duration replaced by the campaign's).
    controllers : tuple of str
    samples : int
        Per grid cell.
    seed : int
    quantities : tuple of Quantity
        In the file's order.
    fault : dict or None
        The base fault spec (parse_fault's fields), or None: the scenario's first fault.
    traces : int
        Samples 0 .. traces - 1 keep a decimated trajectory.
    trace_dt : float
        s between the points of a trace (a multiple of dt).

    """

    name: str
    description: str
    path: str
    text: str
    base: Scenario
    controllers: Tuple[str, ...]
    samples: int
    seed: int
    quantities: Tuple[Quantity, ...]
    fault: Optional[Tuple[Tuple[str, Any], ...]]
    traces: int
    trace_dt: float
    overrides: Tuple[str, ...] = ()
    #: The ROS parameter files the base scenario is resolved over (paths), and their texts.
    params_files: Tuple[str, ...] = ()
    params_text: Tuple[str, ...] = ()

    @property
    def sha256(self) -> str:
        """Return the sha256 of the file's text and its parameter files' texts (hex)."""
        h = hashlib.sha256(self.text.encode())
        for text in self.params_text:
            h.update(b'\0' + text.encode())
        return h.hexdigest()

    @property
    def grid(self) -> Tuple[Quantity, ...]:
        """Return the quantities with a grid, in the file's order (the first is slowest)."""
        return tuple(q for q in self.quantities if q.dist.is_grid)

    @property
    def cells(self) -> int:
        """Return how many grid cells there are (1 without a grid)."""
        return int(np.prod([len(q.dist.values) for q in self.grid])) if self.grid else 1

    @property
    def size(self) -> int:
        """Return the number of samples: ``samples`` per cell."""
        return self.samples * self.cells

    @property
    def runs(self) -> int:
        """Return the number of runs the results hold: samples x controllers."""
        return self.size * len(self.controllers)

    def quantity(self, name: str) -> Optional[Quantity]:
        """Return the quantity called ``name``, or None if it is not varied."""
        return next((q for q in self.quantities if q.name == name), None)


@dataclass(frozen=True)
class Sample:
    """One sample of a campaign: its index, its grid cell, the values drawn, its scenario.

    ``values`` maps each quantity's name to its value (float, int or str);
    ``scenario`` is the run every controller of the campaign runs.
    """

    index: int
    cell: int
    values: Tuple[Tuple[str, Any], ...]
    scenario: Scenario

    @property
    def fault(self) -> Optional[ActuatorFault]:
        """Return the sample's fault, or None for a healthy sample."""
        return self.scenario.faults[0] if self.scenario.faults else None

"""Monte-Carlo robustness campaigns: a file, its samples, and a batch of them as plain data.

A campaign file (``config/campaigns/NAME.yaml``) names a base scenario, the controllers,
the number of samples, a seed and a distribution for each varied quantity::

    name: parameter_mismatch
    description: ...
    scenario: normal              # a shipped scenario's name, or a file (relative to here)
    overrides: []                 # -p overrides of the base, 'node:name:=value'
    controllers: [afsmc, lqr]     # every sample runs with each of them
    samples: 200                  # per cell of the grid (one cell without a grid)
    seed: 20                      # with the index, decides every sample
    duration: 30.0                # s, optional: the scenario's by default
    traces: 200                   # samples whose decimated trajectory is kept
    trace_dt: 0.01                # s between the points of a trace
    fault: {actuator: 2, mode: loe, effectiveness: 0.5, at: 10.0}   # optional base fault
    vary:
      mismatch.level: {dist: grid, values: [0.1, 0.2, 0.3]}
      mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}
      fault.at: {dist: uniform, low: 2.0, high: 28.0}

The varied quantities, by namespace:

- ``plant.X`` (a numeric field of :class:`~hover_afsmc.core.params.PlantParams`): the
  value of X in the plant **and** in every controller's model (a different plant that
  the controllers know exactly);
- ``mismatch.X`` (a numeric field of PlantParams, or ``thrust_per_volt``, ``dac_limit``,
  ``amp_gain``, ``amp_limit`` of the rig's controller side): the relative error of the
  plant against the controllers' model.  The plant's X becomes ``X (1 + level d)``, with d
  drawn from the distribution and ``level`` the optional ``mismatch.level`` (1 without
  it); every controller's model keeps the value it had.  "J_phi 20 % off" is
  ``mismatch.J_phi`` on [-0.2, 0.2], or ``mismatch.level: 0.2`` with d on [-1, 1];
- ``rig.X`` (a numeric field of :class:`~hover_afsmc.core.rig.RigParams`): the rig of the
  plant, and the controllers' model of its output stage; ``rig.noise_seed`` with
  ``dist: seed`` gives each sample its own sensor noise (a hardware rig with noise);
- ``fault.X`` (``actuator``, ``mode``, ``effectiveness``, ``stuck_at``, ``at``): the one
  fault of the sample, over the campaign's ``fault`` (or the scenario's first fault);
  ``mode`` takes ``none``, ``loe``, ``lip`` (and the long names).  The sample's fault
  replaces the scenario's faults.

Distributions (``dist``):

- ``uniform``: ``low``, ``high``;
- ``normal``: ``mean``, ``std``, ``low``, ``high``: truncated to [low, high] (drawn by the
  inverse CDF of the truncated normal, never clipped: the bounds are never hit more often
  than the density says);
- ``grid``: ``values`` (a list), or ``low``, ``high``, ``n`` (n evenly spaced levels): the
  grids of a campaign form cells (their Cartesian product, first quantity slowest), and
  ``samples`` is per cell;
- ``choice``: ``values``: one drawn per sample with equal probability (names, integers);
- ``seed``: an integer in [0, 2^31 - 1] (``rig.noise_seed``).

Every sample is rebuilt from (campaign, index): sample i lies in cell ``i % cells``, and
each random quantity is drawn from its own PCG64 stream seeded by
``SeedSequence([seed, i, crc32(name)])``, so that adding or removing a quantity leaves the
draws of the others unchanged, and any engine on any machine builds the same sample.

:func:`run_batch` runs samples on the batched simulator and returns one row of metrics
per sample and controller, computed while the batch runs (no trajectory is kept but the
decimated traces of the first ``traces`` samples).  It is a plain function of
(campaign, indices): any engine can run it (``hover_afsmc.analysis.campaign_dask`` runs
it on Dask).
"""

from dataclasses import asdict, dataclass, fields, replace
import hashlib
import math
import pathlib
import zlib
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.config import ConfigError, read_yaml
from hover_afsmc.core.controllers import available_controllers, controller_class
from hover_afsmc.core.controllers import make_loop_controller, RegistryError
from hover_afsmc.core.faults import ActuatorFault, FaultMode, FaultModel, FaultSpecError
from hover_afsmc.core.faults import parse_fault, parse_mode
from hover_afsmc.core.metrics import BAND, recovery_from_last, settled_mask, SETTLE_TIME
from hover_afsmc.core.params import ParameterError, PlantParams, SimParams
from hover_afsmc.core.plant import HoverPlant, StackedPlantParams
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams
from hover_afsmc.core.scenario import Scenario
from hover_afsmc.core.simulator import ControllerStack, run_loop

_Floats = npt.NDArray[np.float64]

CAMPAIGN_KEYS: Tuple[str, ...] = ('name', 'description', 'scenario', 'overrides',
                                  'controllers', 'samples', 'seed', 'duration', 'traces',
                                  'trace_dt', 'fault', 'vary')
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
            from scipy.special import ndtr, ndtri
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

    @property
    def sha256(self) -> str:
        """Return the sha256 of the file's text (hex)."""
        return hashlib.sha256(self.text.encode()).hexdigest()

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


# -- the file ---------------------------------------------------------------------------


def campaign_dir() -> pathlib.Path:
    """Return the directory of the shipped campaign files (``config/campaigns``)."""
    from hover_afsmc.core.config import config_dir
    return config_dir() / 'campaigns'


def resolve_campaign_path(name_or_path: StrPath) -> pathlib.Path:
    """Resolve a shipped campaign's name or a path to its file."""
    p = pathlib.Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.parent != pathlib.Path('.'):
        return p
    path = campaign_dir() / f'{name_or_path}.yaml'
    if not path.is_file():
        known = sorted(q.stem for q in campaign_dir().glob('*.yaml'))
        raise CampaignError(f'unknown campaign {name_or_path!r}; available: '
                            f'{", ".join(known)}')
    return path


def read_campaign(name_or_path: StrPath) -> Campaign:
    """Read, check and resolve a campaign file.

    Raises
    ------
    CampaignError
        One line naming the file and the key (an unknown key or parameter, a bad
        distribution, bounds outside a parameter's range, a fault the model refuses),
        before any sample runs.

    """
    path = resolve_campaign_path(name_or_path)
    data = read_yaml(path)
    try:
        text = path.read_text()
    except OSError as exc:     # read_yaml read it a moment ago
        raise CampaignError(f'{path}: cannot read: {exc.strerror}') from None
    return _campaign(data, text, path)


def _err(path: pathlib.Path, key: str, message: str) -> CampaignError:
    return CampaignError(f'{path}: {key}: {message}')


def _integer(path: pathlib.Path, key: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _err(path, key, f'must be an integer, got {value!r}')
    if not low <= value <= high:
        raise _err(path, key, f'must lie in [{low}, {high}], got {value}')
    return value


def _number(path: pathlib.Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(path, key, f'must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise _err(path, key, f'must be finite, got {value!r}')
    return v


def _base_scenario(path: pathlib.Path, data: Mapping[str, Any]) -> Scenario:
    from hover_afsmc.core.runconfig import parse_override, resolve
    sc = data.get('scenario', 'normal')
    if not isinstance(sc, str) or not sc:
        raise _err(path, 'scenario', f'must be a scenario name or a file, got {sc!r}')
    if sc.endswith(('.yaml', '.yml')) or '/' in sc:
        p = pathlib.Path(sc)
        if not p.is_absolute() and (path.parent / p).is_file():
            sc = str(path.parent / p)
    raw = data.get('overrides') or []
    if not isinstance(raw, list) or not all(isinstance(o, str) for o in raw):
        raise _err(path, 'overrides', "must be a list of 'node:name:=value' strings")
    try:
        return resolve(sc, [], [parse_override(o) for o in raw]).scenario
    except ConfigError as exc:
        raise _err(path, 'scenario', str(exc)) from None


def _distribution(path: pathlib.Path, key: str, spec: Any) -> Distribution:
    if not isinstance(spec, dict):
        raise _err(path, key, 'must be a mapping such as {dist: uniform, low: 0.8, high: 1.2}')
    kind = spec.get('dist')
    if kind not in DISTRIBUTIONS:
        raise _err(path, key, f'dist must be one of {", ".join(DISTRIBUTIONS)}, got {kind!r}')
    required, optional = DISTRIBUTIONS[kind]
    unknown = sorted(map(str, set(spec) - {'dist'} - set(required) - set(optional)))
    if unknown:
        allowed = ', '.join(required + optional) or 'nothing else'
        raise _err(path, key, f'unknown key {unknown[0]!r} for dist {kind}; allowed: '
                              f'{allowed}')
    missing = [k for k in required if k not in spec]
    if missing:
        raise _err(path, key, f'dist {kind} needs {", ".join(required)}; missing {missing[0]}')
    if kind == 'uniform':
        low, high = (_number(path, f'{key}: {k}', spec[k]) for k in ('low', 'high'))
        if not low < high:
            raise _err(path, key, f'low ({low:g}) must be < high ({high:g})')
        return Distribution(kind, low, high)
    if kind == 'normal':
        mean, std, low, high = (_number(path, f'{key}: {k}', spec[k])
                                for k in ('mean', 'std', 'low', 'high'))
        if not std > 0.0:
            raise _err(path, key, f'std must be > 0, got {std:g}')
        if not low < high:
            raise _err(path, key, f'low ({low:g}) must be < high ({high:g})')
        if not low - 6.0 * std < mean < high + 6.0 * std:
            raise _err(path, key, f'mean {mean:g} lies more than 6 std outside [{low:g}, '
                                  f'{high:g}]: the truncated normal is a point mass')
        return Distribution(kind, low, high, mean, std)
    if kind == 'seed':
        return Distribution(kind)
    if kind == 'grid' and 'values' not in spec:
        if not {'low', 'high', 'n'} <= set(spec):
            raise _err(path, key, 'dist grid needs values, or low, high and n')
        low, high = (_number(path, f'{key}: {k}', spec[k]) for k in ('low', 'high'))
        n = _integer(path, f'{key}: n', spec['n'], 1, 10_000)
        if n > 1 and not low < high:
            raise _err(path, key, f'low ({low:g}) must be < high ({high:g})')
        return Distribution(kind, low, high, values=tuple(
            float(v) for v in (np.linspace(low, high, n) if n > 1 else [low])))
    if kind == 'grid' and set(spec) & {'low', 'high', 'n'}:
        raise _err(path, key, 'dist grid takes values, or low, high and n, not both')
    values = spec['values']
    if not isinstance(values, list) or not values:
        raise _err(path, key, f'values must be a non-empty list, got {values!r}')
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise _err(path, key, f'values must be numbers or names, got {v!r}')
        if isinstance(v, float) and not math.isfinite(v):
            raise _err(path, key, f'values must be finite, got {v!r}')
    if len(set(values)) != len(values):
        raise _err(path, key, 'values must not repeat')
    return Distribution(kind, values=tuple(values))


def _typed_values(path: pathlib.Path, key: str, dist: Distribution, kind: type,
                  what: str) -> Distribution:
    """Check that ``dist`` gives values of ``kind`` (int, float or str); convert its list."""
    if kind is str:
        names = all(isinstance(v, str) for v in dist.values)
        if dist.kind not in ('choice', 'grid') or not names:
            raise _err(path, key, f'{what} takes names: use dist choice or grid with '
                                  'values')
        return dist
    if dist.kind == 'seed' and kind is not int:
        raise _err(path, key, 'dist seed gives integers; only a seed takes it')
    if any(isinstance(v, str) for v in dist.values):
        raise _err(path, key, f'{what} takes numbers, got {dist.values!r}')
    if kind is int:
        if dist.kind in ('uniform', 'normal'):
            raise _err(path, key, f'{what} is an integer: use dist choice or grid with '
                                  'integer values')
        if not all(isinstance(v, int) or float(v).is_integer() for v in dist.values):
            raise _err(path, key, f'{what} is an integer, got {dist.values!r}')
        return replace(dist, values=tuple(int(v) for v in dist.values))
    return replace(dist, values=tuple(float(v) for v in dist.values))


def _quantity(path: pathlib.Path, name: Any, spec: Any, base: Scenario) -> Quantity:
    key = f'vary: {name}'
    if not isinstance(name, str) or '.' not in name:
        raise _err(path, 'vary', f'{name!r}: a quantity is namespace.field, the namespaces '
                                 f'are {", ".join(NAMESPACES)}')
    space, field = name.split('.', 1)
    if space not in NAMESPACES:
        raise _err(path, key, f'unknown namespace {space!r}; the namespaces are '
                              f'{", ".join(NAMESPACES)}')
    dist = _distribution(path, key, spec)
    if space == 'plant':
        if field not in PLANT_NUMERIC:
            raise _err(path, key, f'unknown parameter {field!r}; plant takes '
                                  f'{", ".join(PLANT_NUMERIC)}')
        dist = _typed_values(path, key, dist, PLANT_NUMERIC[field], field)
    elif space == 'mismatch':
        known = ('level',) + tuple(PLANT_NUMERIC) + RIG_MISMATCH_FIELDS
        if field not in known:
            raise _err(path, key, f'unknown parameter {field!r}; mismatch takes '
                                  f'{", ".join(known)}')
        dist = _typed_values(path, key, dist, float, field)
        if field in RIG_MISMATCH_FIELDS and not base.rig.hardware:
            raise _err(path, key, f'{field} is a stage of the hardware rig; the base '
                                  'scenario runs the ideal rig (give it rig: hardware)')
        if field == 'level' and min(dist.support()) < 0.0:
            raise _err(path, key, f'a mismatch level is >= 0, got {min(dist.support()):g}')
    elif space == 'rig':
        if field not in RIG_NUMERIC:
            raise _err(path, key, f'unknown parameter {field!r}; rig takes '
                                  f'{", ".join(RIG_NUMERIC)}')
        if field == 'noise_seed' and not (base.rig.hardware and base.rig.sensor_noise > 0.0):
            raise _err(path, key, 'the base scenario has no sensor noise (it needs rig: '
                                  'hardware and rig_overrides: {sensor_noise: ...}): a '
                                  'noise seed would change nothing')
        if not base.rig.hardware:
            raise _err(path, key, 'the base scenario runs the ideal rig, which has no '
                                  'stages: give it rig: hardware')
        dist = _typed_values(path, key, dist, RIG_NUMERIC[field], field)
    else:
        if field not in FAULT_FIELDS:
            raise _err(path, key, f'unknown fault field {field!r}; fault takes '
                                  f'{", ".join(FAULT_FIELDS)}')
        kind = {'actuator': int, 'mode': str}.get(field, float)
        dist = _typed_values(path, key, dist, kind, field)
        if field == 'mode':
            for v in dist.values:
                try:
                    parse_mode(v)
                except FaultSpecError as exc:
                    raise _err(path, key, str(exc)) from None
    if dist.kind == 'seed' and name != 'rig.noise_seed':
        raise _err(path, key, 'dist seed is for rig.noise_seed')
    return Quantity(name, space, field, dist)


def _campaign(data: Mapping[str, Any], text: str, path: pathlib.Path) -> Campaign:
    unknown = sorted(map(str, set(data) - set(CAMPAIGN_KEYS)))
    if unknown:
        raise CampaignError(f'{path}: unknown key {unknown[0]!r}; allowed: '
                            f'{", ".join(CAMPAIGN_KEYS)}')
    name = data.get('name', path.stem)
    if not isinstance(name, str) or not name:
        raise _err(path, 'name', f'must be a string, got {name!r}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise _err(path, 'description', 'must be a string')
    base = _base_scenario(path, data)
    if 'duration' in data:
        try:
            base = replace(base, sim=SimParams(dt=base.sim.dt, duration=_number(
                path, 'duration', data['duration'])))
        except ParameterError as exc:
            raise _err(path, 'duration', str(exc)) from None
    ctrls = data.get('controllers', ['afsmc', 'lqr'])
    if not isinstance(ctrls, list) or not ctrls:
        raise _err(path, 'controllers', 'must be a list of '
                                        f'{", ".join(available_controllers())}')
    for c in ctrls:
        try:
            controller_class(c)
        except RegistryError as exc:
            raise _err(path, 'controllers', str(exc)) from None
    if len(set(ctrls)) != len(ctrls):
        raise _err(path, 'controllers', 'a controller is named twice')
    if 'samples' not in data:
        raise _err(path, 'samples', 'missing: the number of samples (per grid cell)')
    samples = _integer(path, 'samples', data['samples'], 1, MAX_SAMPLES)
    if 'seed' not in data:
        raise _err(path, 'seed', 'missing: an integer >= 0 that decides every sample')
    seed = _integer(path, 'seed', data['seed'], 0, 2 ** 63 - 1)
    traces = _integer(path, 'traces', data.get('traces', 200), 0, MAX_SAMPLES)
    trace_dt = _number(path, 'trace_dt', data.get('trace_dt', 0.01))
    dt = base.sim.dt
    if not dt <= trace_dt <= base.sim.duration or abs(trace_dt / dt - round(trace_dt / dt)) \
            > 1e-9:
        raise _err(path, 'trace_dt', f'must be a multiple of dt ({dt:g} s) within the run, '
                                     f'got {trace_dt:g}')
    fault = data.get('fault')
    if fault is not None and not isinstance(fault, dict):
        raise _err(path, 'fault', f'must be a mapping of {", ".join(FAULT_FIELDS)}')
    vary = data.get('vary') or {}
    if not isinstance(vary, dict):
        raise _err(path, 'vary', 'must be a mapping of quantity: distribution')
    quantities = tuple(_quantity(path, k, v, base) for k, v in vary.items())
    if any(q.name == 'mismatch.level' for q in quantities) and not any(
            q.space == 'mismatch' and q.field != 'level' for q in quantities):
        raise _err(path, 'vary: mismatch.level', 'scales the mismatch.X quantities; none is '
                                                 'varied')
    camp = Campaign(name=name, description=description.strip(), path=str(path), text=text,
                    base=base, controllers=tuple(ctrls), samples=samples, seed=seed,
                    quantities=quantities,
                    fault=tuple(fault.items()) if fault is not None else None,
                    traces=traces, trace_dt=trace_dt,
                    overrides=tuple(data.get('overrides') or ()))
    if camp.size > MAX_SAMPLES:
        raise _err(path, 'samples', f'{camp.size} samples ({samples} per cell x '
                                    f'{camp.cells} cells) is more than {MAX_SAMPLES}')
    _check_bounds(camp, path)
    return camp


def _check_bounds(camp: Campaign, path: pathlib.Path) -> None:
    """Build the extremes of every quantity and the first samples: refuse what fails."""
    levels = camp.quantity('mismatch.level')
    scale = max(levels.dist.support()) if levels else 1.0
    base_fault = _base_fault(camp)
    for q in camp.quantities:
        key = f'vary: {q.name}'
        for v in q.dist.support():
            try:
                if q.space == 'plant':
                    _plant_set(camp.base.plant, q.field, v)
                elif q.space == 'rig':
                    replace(camp.base.rig, **{q.field: v})
                elif q.space == 'mismatch' and q.field != 'level':
                    factor = 1.0 + scale * v
                    if q.field in PLANT_NUMERIC:
                        replace(camp.base.plant, **{q.field: getattr(
                            camp.base.plant, q.field) * factor})
                    else:
                        replace(camp.base.rig, **{q.field: getattr(
                            camp.base.rig, q.field) * factor})
            except ParameterError as exc:
                raise _err(path, key, f'{v!r} is outside the range: {exc}') from None
    fault_qs = [q for q in camp.quantities if q.space == 'fault']
    if fault_qs:
        # A representative fault: the base one, each varied field at its first value.
        rep = dict(base_fault or {})
        rep.update({q.field: q.dist.support()[0] for q in fault_qs})
        for need in ('actuator', 'mode'):
            if need not in rep:
                raise _err(path, f'vary: {fault_qs[0].name}', f'the fault has no {need}: give '
                           'fault: {actuator: ..., mode: ...}, vary fault.' + need + ', or '
                           'start from a scenario with a fault')
        modes = _fault_modes(camp, rep)
        for q in fault_qs:
            for v in q.dist.support():
                for mode in ([v] if q.field == 'mode' else modes):
                    spec = {**rep, 'mode': mode, q.field: v}
                    try:
                        _fault(spec, camp.base)
                    except FaultSpecError as exc:
                        raise _err(path, f'vary: {q.name}', f'{v!r} with mode {mode}: {exc}') \
                            from None
    if camp.fault is not None:
        try:
            _fault(dict(camp.fault), camp.base)
        except FaultSpecError as exc:
            if not any(q.space == 'fault' for q in camp.quantities):
                raise _err(path, 'fault', str(exc)) from None
    for i in range(min(camp.size, 4)):
        try:
            sample(camp, i)
        except (ParameterError, FaultSpecError, ValueError) as exc:
            raise _err(path, 'vary', f'sample {i}: {exc}') from None


def _plant_set(plant: PlantParams, field: str, value: Any) -> PlantParams:
    return replace(plant, **{field: value})


def _base_fault(camp: Campaign) -> Optional[Dict[str, Any]]:
    """Return the base fault spec: the campaign's, else the scenario's first, else None."""
    if camp.fault is not None:
        return dict(camp.fault)
    if camp.base.faults:
        f = camp.base.faults[0]
        spec: Dict[str, Any] = {'actuator': f.actuator, 'mode': f.mode.value, 'at': f.at}
        if f.mode is FaultMode.LOSS_OF_EFFECTIVENESS:
            spec['effectiveness'] = f.effectiveness
        if f.stuck_at is not None:
            spec['stuck_at'] = f.stuck_at
        return spec
    return None


def _fault_modes(camp: Campaign, base: Optional[Dict[str, Any]]) -> List[Any]:
    q = camp.quantity('fault.mode')
    if q is not None:
        return [m for m in q.dist.values if parse_mode(m) is not FaultMode.NONE]
    return [base['mode']] if base and 'mode' in base else []


def _fault(spec: Dict[str, Any], sc: Scenario) -> Optional[ActuatorFault]:
    """Return the fault of a spec, None for mode none; fields of the other mode are dropped."""
    spec = dict(spec)
    if 'mode' not in spec:
        raise FaultSpecError('mode', 'missing; one of none, loe, lip')
    mode = parse_mode(spec['mode'])
    if mode is FaultMode.NONE:
        return None
    if mode is not FaultMode.LOSS_OF_EFFECTIVENESS:
        spec.pop('effectiveness', None)
    if mode is not FaultMode.LOCK_IN_PLACE:
        spec.pop('stuck_at', None)
    return parse_fault(spec, sc.plant.input_limit, duration=sc.sim.duration,
                       limit_mode=sc.plant.input_limit_mode)


# -- samples ----------------------------------------------------------------------------


def _stream(seed: int, index: int, name: str) -> np.random.Generator:
    """Return the PCG64 stream of one quantity of one sample."""
    ss = np.random.SeedSequence([seed, index, zlib.crc32(name.encode())])
    return np.random.Generator(np.random.PCG64(ss))


def draw(camp: Campaign, index: int) -> Dict[str, Any]:
    """Return the values of sample ``index``: quantity name -> value, in the file's order.

    Raises
    ------
    IndexError
        If the index is outside [0, size).

    """
    if not 0 <= index < camp.size:
        raise IndexError(f'sample {index} outside the campaign (0 .. {camp.size - 1})')
    cell = index % camp.cells
    digits: Dict[str, Any] = {}
    for q in reversed(camp.grid):            # the last grid quantity varies fastest
        n = len(q.dist.values)
        digits[q.name] = q.dist.values[cell % n]
        cell //= n
    out: Dict[str, Any] = {}
    for q in camp.quantities:
        out[q.name] = (digits[q.name] if q.dist.is_grid
                       else q.dist.draw(_stream(camp.seed, index, q.name)))
    return out


def build_scenario(camp: Campaign, values: Mapping[str, Any], name: str = '') -> Scenario:
    """Return the base scenario with the values of a sample applied (module docstring).

    Raises
    ------
    ParameterError, FaultSpecError
        If a value is outside its parameter's range or the fault is refused.

    """
    base = camp.base
    plant, rig = base.plant, base.rig
    models = {c: base.model(c) for c in available_controllers()}
    rig_models = {c: base.rig_model(c) for c in available_controllers()}
    plant_vals = {q.field: values[q.name] for q in camp.quantities if q.space == 'plant'}
    if plant_vals:
        plant = replace(plant, **plant_vals)
        models = {c: replace(m, **plant_vals) for c, m in models.items()}
    rig_vals = {q.field: values[q.name] for q in camp.quantities if q.space == 'rig'}
    if rig_vals:
        rig = replace(rig, **rig_vals)
        own = {k: v for k, v in rig_vals.items() if k in CONTROLLER_RIG_FIELDS}
        rig_models = {c: replace(m, **own) for c, m in rig_models.items()}
    level = float(values.get('mismatch.level', 1.0))
    for q in camp.quantities:
        if q.space != 'mismatch' or q.field == 'level':
            continue
        factor = 1.0 + level * float(values[q.name])
        if q.field in PLANT_NUMERIC:
            plant = replace(plant, **{q.field: getattr(plant, q.field) * factor})
        else:
            rig = replace(rig, **{q.field: getattr(rig, q.field) * factor})
    faults = base.faults
    fault_vals = {q.field: values[q.name] for q in camp.quantities if q.space == 'fault'}
    if fault_vals or camp.fault is not None:
        spec = _base_fault(camp) or {}
        spec.update(fault_vals)
        sc_for_fault = replace(base, plant=plant)
        fault = _fault(spec, sc_for_fault)
        faults = (fault,) if fault is not None else ()
    return replace(base, name=name or base.name, plant=plant, rig=rig, faults=faults,
                   models=tuple((c, m) for c, m in models.items() if m != plant),
                   rig_models=tuple((c, m) for c, m in rig_models.items() if m != rig))


def sample(camp: Campaign, index: int) -> Sample:
    """Rebuild sample ``index`` of the campaign, deterministically from (seed, index)."""
    values = draw(camp, index)
    sc = build_scenario(camp, values, f'{camp.name}-{index}')
    return Sample(index, index % camp.cells, tuple(values.items()), sc)


def mismatch_size(camp: Campaign, values: Mapping[str, Any]) -> float:
    """Return the largest relative error |level d| of the sample's mismatch (0 if none)."""
    level = float(values.get('mismatch.level', 1.0))
    errs = [abs(level * float(values[q.name])) for q in camp.quantities
            if q.space == 'mismatch' and q.field != 'level']
    return max(errs, default=0.0)


def onset_in_transient(sc: Scenario, at: float) -> bool:
    """Tell whether an onset falls within SETTLE_TIME after a reference step (s)."""
    return any(te - 1e-12 <= at < te + SETTLE_TIME - 1e-12
               for te in SquareWave(sc.reference).edges(sc.sim.duration))


def batches(camp: Campaign, batch_size: int) -> List[range]:
    """Split the samples into batches of ``batch_size`` consecutive indices (the last shorter)."""
    if batch_size < 1:
        raise ValueError('batch_size must be >= 1')
    return [range(s, min(s + batch_size, camp.size)) for s in range(0, camp.size, batch_size)]


# -- a batch ----------------------------------------------------------------------------

#: The metric columns of a row (after the sample's columns), for docs and the report.
METRICS: Tuple[str, ...] = (
    'settled_rms', 'settled_peak', 'peak_error', 'effort_rms', 'force_peak', 'dev_rms',
    'dev_peak', 'recovery', 'healthy_settled_rms', 'diverged', 'diverged_at',
    'healthy_diverged', 'tracks', 'healthy_tracks', 'recovered')


def run_batch(camp: Campaign, indices: Sequence[int]) -> List[Dict[str, Any]]:
    """Run samples of a campaign with every controller; one row of metrics per run.

    Samples with the same rig stages run as one batch of the batched simulator; a sample
    with a fault also runs its healthy twin (the same sample without the fault, in the
    same batch), against which the deviation and the recovery are measured.  Metrics are
    accumulated step by step; only the decimated traces of samples below
    ``camp.traces`` are kept.

    Parameters
    ----------
    camp : Campaign
    indices : sequence of int
        Sample indices.

    Returns
    -------
    list of dict
        One per (sample, controller), samples in the given order, controllers in the
        campaign's: ``index``, ``cell``, ``controller``, the value of each quantity (by
        its name), the fault (``fault_mode`` none/loe/lip, ``fault_actuator``,
        ``fault_size``: lambda or N, NaN to hold; ``fault_at``, s),
        ``onset_in_transient``, ``mismatch`` (:func:`mismatch_size`) and the metrics
        (angles in rad, commands in N, or V on the hardware rig):

        - ``settled_rms``, ``settled_peak``: worst-axis RMS and peak of the error y_d - y
          after the onset (the whole run without a fault), 1 s after each reference
          step left out; ``peak_error``: its peak with the steps;
        - ``effort_rms``, ``force_peak``: RMS and peak of the command over the run;
        - ``dev_rms``, ``dev_peak``: worst axis, angles minus the healthy twin's, after
          the onset; ``recovery``: s, ``inf`` if never back inside the band
          (:func:`~hover_afsmc.core.metrics.recovery_time`); NaN without a fault;
        - ``healthy_settled_rms``: the twin's settled RMS over the same window;
        - ``diverged``, ``diverged_at`` (s), ``healthy_diverged``;
        - ``tracks`` (settled RMS below the band), ``healthy_tracks``, ``recovered``
          (a finite recovery; None without a fault);
        - ``trace_phi``, ``trace_theta``, ``trace_psi`` (rad) and ``trace_dev`` (rad, the
          worst axis's deviation), every ``trace_dt`` from t = 0, for traced samples
          (None otherwise).

        A diverged run's metrics are NaN.

    """
    samples = [sample(camp, int(i)) for i in indices]
    groups: Dict[Any, List[Sample]] = {}
    for s in samples:
        groups.setdefault(replace(s.scenario.rig, noise_seed=0), []).append(s)
    rows: Dict[Tuple[int, str], Dict[str, Any]] = {}
    for group in groups.values():
        rows.update(_run_group(camp, group))
    return [rows[(s.index, c)] for s in samples for c in camp.controllers]


def _edge_windows(t: npt.NDArray[Any], edges: Sequence[float]
                  ) -> Tuple[npt.NDArray[np.bool_], _Floats]:
    """Per step: inside a settle window of the latest step edge, and that edge (s, -inf)."""
    latest = np.full(len(t), -math.inf)
    for te in edges:
        latest[t >= te - 1e-12] = te
    return t < latest + SETTLE_TIME - 1e-12, latest


def _run_group(camp: Campaign, samples: Sequence[Sample]
               ) -> Dict[Tuple[int, str], Dict[str, Any]]:
    """Run samples that share the rig stages as one batch; rows by (index, controller)."""
    sc0 = samples[0].scenario
    dt, n = sc0.sim.dt, sc0.sim.steps
    t = np.arange(n) * dt
    edges = SquareWave(sc0.reference).edges(sc0.sim.duration)
    settled = settled_mask(t, edges)
    in_win, latest = _edge_windows(t, edges)
    runs: List[Tuple[Scenario, str]] = []
    mains: List[Tuple[Sample, str, int, int]] = []      # sample, controller, run, twin run
    for s in samples:
        for c in camp.controllers:
            r = len(runs)
            runs.append((s.scenario, c))
            twin = -1
            if s.scenario.faults:
                twin = len(runs)
                runs.append((s.scenario.healthy(), c))
            mains.append((s, c, r, twin))
    # One controller object per (controller, design, model, output stage), as simulate_many.
    ctrl_groups: Dict[Any, Tuple[RigParams, List[int]]] = {}
    for r, (sc, c) in enumerate(runs):
        rm = sc.rig_model(c)
        key = (c, sc.controller_params(c), sc.model(c),
               tuple(getattr(rm, f) for f in CONTROLLER_RIG_FIELDS))
        ctrl_groups.setdefault(key, (rm, []))[1].append(r)
    order = [r for _, idx in ctrl_groups.values() for r in idx]
    b = len(order)
    pos = np.empty(b, dtype=np.int64)
    pos[order] = np.arange(b)
    stack = ControllerStack([(make_loop_controller(c, model, rm, dt, design), len(idx))
                             for (c, design, model, _), (rm, idx) in ctrl_groups.items()])
    faults = FaultModel((b,))
    for brow, r in enumerate(order):
        for af in runs[r][0].faults:
            faults.schedule(af, (brow,))
    plants = [runs[r][0].plant for r in order]
    plant = HoverPlant(plants[0] if all(p == plants[0] for p in plants)
                       else StackedPlantParams(plants))
    ref = SquareWave(sc0.reference).table(n, dt)
    seeds = [runs[r][0].rig.noise_seed for r in order]

    m = len(mains)
    mrow = pos[[r for _, _, r, _ in mains]]
    at = np.array([s.fault.at if s.fault is not None else 0.0 for s, _, _, _ in mains])
    k0 = np.searchsorted(t, at - 1e-12, side='left')
    has = np.array([tw >= 0 for _, _, _, tw in mains])
    fi = np.nonzero(has)[0]                          # mains with a fault (and a twin)
    trow = pos[[tw for _, _, _, tw in mains if tw >= 0]]
    at_f, k0_f = at[fi], k0[fi]
    sq, cnt = np.zeros((m, 3)), np.zeros(m)
    speak, perr = np.zeros(m), np.zeros(m)
    usq, upeak = np.zeros(m), np.zeros(m)
    hsq, hcnt = np.zeros((len(fi), 3)), np.zeros(len(fi))
    dsq, dcnt = np.zeros((len(fi), 3)), np.zeros(len(fi))
    dpeak = np.zeros(len(fi))
    last_out = np.full(len(fi), -1)
    every = int(round(camp.trace_dt / dt))
    traced = np.array([s.index < camp.traces for s, _, _, _ in mains])
    ti = np.nonzero(traced)[0]
    n_tr = (n + every - 1) // every
    tr_ang = np.full((len(ti), n_tr, 3), np.nan, dtype=np.float32)
    tr_dev = np.full((len(ti), n_tr), np.nan, dtype=np.float32)
    f_of = np.full(m, -1)
    f_of[fi] = np.arange(len(fi))
    ti_f = f_of[ti]
    ti_has = ti_f >= 0

    mrow_f = mrow[fi]
    k0f = k0.astype(float)
    k0_ff = k0_f.astype(float)

    def observe(k: int, x: _Floats, u: _Floats, f: _Floats, y: _Floats) -> None:
        # Masks as 0/1 factors: adding 0 leaves a sum as it is, so every accumulation is
        # the one of the steps inside its window, bit for bit (and cheaper than indexing).
        ang = x[:, 0::2]
        a_m = ang.take(mrow, axis=0)
        e = ref[k] - a_m
        pm = (k >= k0f).astype(float)
        ae = np.abs(e).max(axis=1) * pm
        if settled[k]:
            sq[:] += e * e * pm[:, None]
            cnt[:] += pm
            np.maximum(speak, ae, out=speak)
        np.maximum(perr, ae, out=perr)
        um = u.take(mrow, axis=0)
        usq[:] += (um * um).sum(axis=1)
        np.maximum(upeak, np.abs(um).max(axis=1), out=upeak)
        mag: Optional[_Floats] = None
        if len(fi):
            a_t = ang.take(trow, axis=0)
            pf = (k >= k0_ff).astype(float)
            if settled[k]:
                eh = ref[k] - a_t
                hsq[:] += eh * eh * pf[:, None]
                hcnt[:] += pf
            dev = ang.take(mrow_f, axis=0) - a_t
            dsq[:] += dev * dev * pf[:, None]
            dcnt[:] += pf
            mag = np.abs(dev).max(axis=1)
            np.maximum(dpeak, mag * pf, out=dpeak)
            out = (mag > BAND) & (pf > 0.0)
            if in_win[k]:
                out &= ~(latest[k] > at_f + 1e-12)
            last_out[out] = k
        if len(ti) and k % every == 0:
            j = k // every
            tr_ang[:, j] = a_m[ti]
            if mag is not None and ti_has.any():
                tr_dev[ti_has, j] = mag[ti_f[ti_has]]

    _, _, div = run_loop(plant, stack, faults, ref, np.zeros((b, 6)), dt, observe,
                         single=False, rig=sc0.rig, seeds=seeds)
    div_m = div[mrow]
    div_t = div[trow] if len(fi) else np.zeros(0, dtype=np.int64)
    with np.errstate(invalid='ignore', divide='ignore'):
        settled_rms = np.sqrt(sq / cnt[:, None]).max(axis=1)
        h_rms = np.sqrt(hsq / hcnt[:, None]).max(axis=1)
        d_rms = np.sqrt(dsq / dcnt[:, None]).max(axis=1)
    effort = np.sqrt(usq / (4.0 * n))
    out: Dict[Tuple[int, str], Dict[str, Any]] = {}
    tr_of = {int(i): j for j, i in enumerate(ti)}
    for i, (s, c, _, _) in enumerate(mains):
        values = dict(s.values)
        bad = bool(div_m[i] >= 0)
        nan_if = (lambda v: math.nan if bad else float(v))      # noqa: E731
        fault = s.fault
        row: Dict[str, Any] = {'index': s.index, 'cell': s.cell, 'controller': c}
        row.update(values)
        row.update({
            'fault_mode': MODE_NAMES[fault.mode] if fault else 'none',
            'fault_actuator': fault.actuator if fault else 0,
            'fault_size': (math.nan if fault is None else fault.effectiveness
                           if fault.mode is FaultMode.LOSS_OF_EFFECTIVENESS
                           else (math.nan if fault.stuck_at is None else fault.stuck_at)),
            'fault_at': fault.at if fault else math.nan,
            'onset_in_transient': bool(fault is not None
                                       and onset_in_transient(s.scenario, fault.at)),
            'mismatch': mismatch_size(camp, values),
            'settled_rms': nan_if(settled_rms[i]), 'settled_peak': nan_if(speak[i]),
            'peak_error': nan_if(perr[i]), 'effort_rms': nan_if(effort[i]),
            'force_peak': nan_if(upeak[i]),
            'diverged': bad, 'diverged_at': float(div_m[i]) * dt if bad else math.nan,
        })
        j = int(f_of[i])
        if j >= 0:
            twin_bad = bool(div_t[j] >= 0)
            ok = not bad and not twin_bad
            rec = (recovery_from_last(t, int(last_out[j]), float(at_f[j]), edges) if ok
                   else math.nan)
            row.update({'dev_rms': float(d_rms[j]) if ok else math.nan,
                        'dev_peak': float(dpeak[j]) if ok else math.nan, 'recovery': rec,
                        'healthy_settled_rms': math.nan if twin_bad else float(h_rms[j]),
                        'healthy_diverged': twin_bad})
        else:
            row.update({'dev_rms': math.nan, 'dev_peak': math.nan, 'recovery': math.nan,
                        'healthy_settled_rms': row['settled_rms'], 'healthy_diverged': bad})
        row['tracks'] = bool(not bad and row['settled_rms'] < BAND)
        row['healthy_tracks'] = bool(not row['healthy_diverged']
                                     and row['healthy_settled_rms'] < BAND)
        if fault is None or (not bad and row['healthy_diverged']):
            row['recovered'] = None          # nothing to recover, or no healthy run to meet
        else:
            row['recovered'] = bool(not bad and math.isfinite(row['recovery']))
        jt = tr_of.get(i)
        if jt is not None:
            ang_tr = tr_ang[jt]
            if bad:      # frozen at rest after the divergence: no data
                ang_tr[int(div_m[i]) // every + 1:] = np.nan
            row['trace_phi'] = ang_tr[:, 0].tolist()
            row['trace_theta'] = ang_tr[:, 1].tolist()
            row['trace_psi'] = ang_tr[:, 2].tolist()
            row['trace_dev'] = tr_dev[jt].tolist() if j >= 0 else None
        else:
            row['trace_phi'] = row['trace_theta'] = row['trace_psi'] = None
            row['trace_dev'] = None
        out[(s.index, c)] = row
    return out


def describe(camp: Campaign) -> List[str]:
    """Return lines describing the campaign: base, controllers, samples, each quantity."""
    lines = [f'base scenario: {camp.base.name} ({camp.base.source or "resolved"}), '
             f'{camp.base.sim.duration:g} s at dt = {camp.base.sim.dt:g} s',
             f'controllers: {", ".join(camp.controllers)}',
             f'samples: {camp.size} ({camp.samples} per cell x {camp.cells} cells), '
             f'seed {camp.seed}; {camp.runs} runs']
    base_fault = _base_fault(camp)
    if base_fault:
        lines.append('base fault: ' + ', '.join(f'{k} {v}' for k, v in base_fault.items()))
    for q in camp.quantities:
        lines.append(f'{q.name}: {q.dist.describe()}')
    if camp.overrides:
        lines.append('overrides: ' + ' '.join(camp.overrides))
    return lines


def scenario_parameters(sc: Scenario) -> Dict[str, Any]:
    """Return the plant, models and faults of a sample's scenario as plain data."""
    d = sc.as_dict()
    return {'plant': d['plant'], 'models': d['models'], 'faults': d['faults'],
            'rig': asdict(sc.rig)}

"""Scenario definitions: the paper's four runs and any the user writes, in YAML.

A scenario file (``config/scenarios/NAME.yaml``) holds::

    name: loe_u2                 # must match the file name
    description: ...
    figure: 6                    # the paper's figure, optional
    duration: 30.0               # s
    dt: 0.001                    # s
    plant: paper                 # a preset of PLANT_PRESETS
    plant_overrides: {}          # PlantParams fields to change
    model_overrides: {}          # the controllers' model of the plant, where it differs
    rig: ideal                   # ideal (the paper's equations) or hardware (the bench)
    rig_overrides: {}            # RigParams fields to change (core/rig.py)
    reference: {}                # ReferenceParams fields to change
    afsmc: {}                    # AfsmcParams fields to change
    lqr: {}                      # LqrParams fields to change
    lqi: {}                      # LqiParams fields to change
    NAME: {}                     # the design of another registered controller
    faults:                      # at most one per actuator, validated by parse_fault
      - {actuator: 2, mode: loss_of_effectiveness, effectiveness: 0.5, at: 10.0}

A scenario states what differs from the parameter files; the run configuration
(:mod:`hover_afsmc.core.runconfig`) resolves the two, with ``-p`` overrides, once for every
node.  :func:`load_scenario` is that resolution with the package's defaults.
"""

from dataclasses import asdict, dataclass, replace
import pathlib
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.config import ConfigError, config_dir, read_yaml
from hover_afsmc.core.faults import ActuatorFault
from hover_afsmc.core.controllers.registry import available_controllers, BUILTIN
from hover_afsmc.core.controllers.registry import design_class
from hover_afsmc.core.params import AfsmcParams, LqiParams, LqrParams, PLANT_PRESETS
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.params import ReferenceParams, SimParams
from hover_afsmc.core.rig import RigParams

#: The keys of a scenario file besides the controllers' sections.
BASE_KEYS = ('name', 'description', 'figure', 'duration', 'dt', 'plant', 'plant_overrides',
             'model_overrides', 'rig', 'rig_overrides', 'reference', 'faults')


def scenario_keys() -> Tuple[str, ...]:
    """Return every key a scenario file may have: :data:`BASE_KEYS` and each controller's."""
    return BASE_KEYS[:-1] + available_controllers() + BASE_KEYS[-1:]


@dataclass(frozen=True)
class Scenario:
    """A fully resolved run: timing, plant, reference, controller designs and faults.

    ``models`` holds a controller's model of the plant where it differs from ``plant``
    (:meth:`model`); ``rig`` the stages between controllers and plant, ``rig_models`` a
    controller's model of them where it differs (:meth:`rig_model`).  ``afsmc``, ``lqr``
    and ``lqi`` are the built-ins' designs; ``designs`` those of the other registered
    controllers, by name (:meth:`controller_params` reads both).
    """

    name: str
    description: str
    sim: SimParams
    plant_set: str
    plant: PlantParams
    reference: ReferenceParams
    afsmc: AfsmcParams
    lqr: LqrParams
    faults: Tuple[ActuatorFault, ...]
    lqi: LqiParams = LqiParams()
    figure: int = 0
    source: str = ''
    models: Tuple[Tuple[str, PlantParams], ...] = ()
    rig: RigParams = RigParams()
    rig_models: Tuple[Tuple[str, RigParams], ...] = ()
    designs: Tuple[Tuple[str, Any], ...] = ()

    @property
    def fault_time(self) -> Optional[float]:
        """Return the onset of the first fault (s), or None for a healthy run."""
        return min((f.at for f in self.faults), default=None)

    def healthy(self) -> 'Scenario':
        """Return the same scenario without faults (for the deviation metrics); self if healthy."""
        if not self.faults:
            return self
        return replace(self, name=f'{self.name}_healthy', faults=())

    def controller_params(self, name: str) -> Any:
        """Return the design parameters of controller ``name`` (its defaults if not given).

        Raises RegistryError (a ValueError) naming the installed controllers if ``name``
        is not one.
        """
        cls = design_class(name)
        if name in BUILTIN:
            return getattr(self, name)
        return dict(self.designs).get(name) or cls()

    def model(self, name: str) -> PlantParams:
        """Return controller ``name``'s model of the plant (the plant's own by default)."""
        return dict(self.models).get(name, self.plant)

    def rig_model(self, name: str) -> RigParams:
        """Return controller ``name``'s model of the rig (the plant's own by default)."""
        return dict(self.rig_models).get(name, self.rig)

    def as_dict(self) -> Dict[str, Any]:
        """Return a plain nested dict of every parameter, for metadata and reports."""
        return {
            'name': self.name, 'description': self.description, 'figure': self.figure,
            'duration': self.sim.duration, 'dt': self.sim.dt, 'plant_set': self.plant_set,
            'plant': asdict(self.plant), 'reference': asdict(self.reference),
            'afsmc': asdict(self.afsmc), 'lqr': asdict(self.lqr), 'lqi': asdict(self.lqi),
            **{c: asdict(d) for c, d in self.designs},
            'models': {c: asdict(m) for c, m in self.models},
            'rig': asdict(self.rig), 'rig_models': {c: asdict(m) for c, m in self.rig_models},
            'faults': [{'actuator': f.actuator, 'mode': f.mode.value,
                        'effectiveness': f.effectiveness, 'stuck_at': f.stuck_at,
                        'at': f.at} for f in self.faults],
        }


@dataclass(frozen=True)
class ScenarioFile:
    """A scenario file as written, its structure checked (its values are checked on use).

    Attributes
    ----------
    path : Path
    name, description : str
    figure : int
    dt, duration : float or None
        Given or not.
    plant : str or None
        The plant set, if given.
    plant_overrides, model_overrides, rig_overrides, reference : dict
    rig : str or None
        The rig, if given.
    designs : dict
        Controller name -> its section.
    faults : list of dict, or None
        The fault specs as written (None: not given).

    """

    path: pathlib.Path
    name: str
    description: str
    figure: int
    dt: Optional[float]
    duration: Optional[float]
    plant: Optional[str]
    plant_overrides: Dict[str, Any]
    model_overrides: Dict[str, Any]
    rig: Optional[str]
    rig_overrides: Dict[str, Any]
    reference: Dict[str, Any]
    designs: Dict[str, Dict[str, Any]]
    faults: Optional[List[Dict[str, Any]]]


def scenario_dir() -> pathlib.Path:
    """Return the directory of the scenario YAML files."""
    return config_dir() / 'scenarios'


def list_scenarios() -> List[str]:
    """List the names of the scenarios shipped in ``config/scenarios``, sorted."""
    return sorted(p.stem for p in scenario_dir().glob('*.yaml'))


def resolve_scenario_path(name_or_path: StrPath) -> pathlib.Path:
    """Resolve a scenario name (``loe_u2``) or a path to a YAML file -> the file's path."""
    p = pathlib.Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.parent != pathlib.Path('.'):
        return p
    path = scenario_dir() / f'{name_or_path}.yaml'
    if not path.is_file():
        raise ConfigError(f'unknown scenario {name_or_path!r}; available: '
                          f'{", ".join(list_scenarios())}')
    return path


def _section(data: Mapping[str, Any], key: str, path: pathlib.Path) -> Dict[str, Any]:
    value = data.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f'{path}: {key} must be a mapping, got {type(value).__name__}')
    return value


#: A scenario: a shipped scenario's name, a file, or a scenario file's content.
ScenarioSource = Union[StrPath, Mapping[str, Any]]


def read_scenario(source: ScenarioSource) -> ScenarioFile:
    """Read a scenario file (or its content) and check its structure (keys, section types).

    Raises
    ------
    ConfigError
        Naming the file and the key that is wrong.

    """
    if isinstance(source, Mapping):
        path = pathlib.Path(str(source.get('name', 'scenario')))
        data: Mapping[str, Any] = source
    else:
        path = resolve_scenario_path(source)
        data = read_yaml(path)
    keys = scenario_keys()
    unknown = sorted(map(str, set(data) - set(keys)))
    if unknown:
        raise ConfigError(f'{path}: unknown key {unknown[0]!r}; allowed: '
                          f'{", ".join(keys)}')
    name = data.get('name', path.stem)
    if not isinstance(name, str):
        raise ConfigError(f'{path}: name must be a string, got {name!r}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ConfigError(f'{path}: description must be a string')
    figure = data.get('figure', 0)
    if isinstance(figure, bool) or not isinstance(figure, int):
        raise ConfigError(f'{path}: figure must be an integer, got {figure!r}')
    plant = data.get('plant')
    if plant is not None and not isinstance(plant, str):
        raise ConfigError(f'{path}: plant must be one of {sorted(PLANT_PRESETS)}, '
                          f'got {plant!r}')
    raw_faults = data.get('faults')
    faults: Optional[List[Dict[str, Any]]] = None
    if 'faults' in data:
        raw = [] if raw_faults is None else raw_faults
        if not isinstance(raw, list):
            raise ConfigError(f'{path}: faults must be a list, got {type(raw).__name__}')
        for i, spec in enumerate(raw):
            if not isinstance(spec, dict):
                raise ConfigError(f'{path}: faults[{i}] must be a mapping, got '
                                  f'{type(spec).__name__}')
        faults = list(raw)
    return ScenarioFile(
        path=path, name=name, description=description, figure=figure,
        dt=data.get('dt'), duration=data.get('duration'), plant=plant,
        plant_overrides=_section(data, 'plant_overrides', path),
        model_overrides=_section(data, 'model_overrides', path),
        rig=data.get('rig'), rig_overrides=_section(data, 'rig_overrides', path),
        reference=_section(data, 'reference', path),
        designs={c: _section(data, c, path) for c in available_controllers()},
        faults=faults)

"""Scenario definitions: the paper's four runs and any the user writes, in YAML.

A scenario file (``config/scenarios/NAME.yaml``) holds::

    name: loe_u2                 # must match the file name
    description: ...
    figure: 6                    # the paper's figure, optional
    duration: 30.0               # s
    dt: 0.001                    # s
    plant: paper                 # a preset of PLANT_PRESETS
    plant_overrides: {}          # PlantParams fields to change
    reference: {}                # ReferenceParams fields to change
    afsmc: {}                    # AfsmcParams fields to change
    lqr: {}                      # LqrParams fields to change
    lqi: {}                      # LqiParams fields to change
    faults:                      # at most one per actuator, validated by parse_fault
      - {actuator: 2, mode: loss_of_effectiveness, effectiveness: 0.5, at: 10.0}

Defaults for plant, reference and controllers come from ``config/hover.yaml``, the file
the ROS nodes load, so the scenario only states what differs.
"""

from dataclasses import asdict, dataclass, replace
import pathlib
from typing import Any, Dict, List, Optional, Tuple, Type

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.config import ConfigError, config_dir, node_parameters, read_yaml
from hover_afsmc.core.config import split_known
from hover_afsmc.core.faults import ActuatorFault, FaultSpecError, parse_fault
from hover_afsmc.core.params import AfsmcParams, LqiParams, LqrParams, ParameterError
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.params import PlantParams, ReferenceParams, SimParams, from_mapping

#: The design dataclass of each controller: its scenario key and its node's section
#: ``/**/NAME_controller`` in config/hover.yaml.
DESIGNS: Dict[str, Type[Any]] = {'afsmc': AfsmcParams, 'lqr': LqrParams, 'lqi': LqiParams}

SCENARIO_KEYS = ('name', 'description', 'figure', 'duration', 'dt', 'plant',
                 'plant_overrides', 'reference') + tuple(DESIGNS) + ('faults',)


@dataclass(frozen=True)
class Scenario:
    """A fully resolved run: timing, plant, reference, controller designs and faults."""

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
        """Return the design parameters of controller ``name``."""
        if name not in DESIGNS:
            raise KeyError(f'no design parameters for controller {name!r}; '
                           f'known: {", ".join(sorted(DESIGNS))}')
        return getattr(self, name)

    def as_dict(self) -> Dict[str, Any]:
        """Return a plain nested dict of every parameter, for metadata and reports."""
        return {
            'name': self.name, 'description': self.description, 'figure': self.figure,
            'duration': self.sim.duration, 'dt': self.sim.dt, 'plant_set': self.plant_set,
            'plant': asdict(self.plant), 'reference': asdict(self.reference),
            'afsmc': asdict(self.afsmc), 'lqr': asdict(self.lqr), 'lqi': asdict(self.lqi),
            'faults': [{'actuator': f.actuator, 'mode': f.mode.value,
                        'effectiveness': f.effectiveness, 'stuck_at': f.stuck_at,
                        'at': f.at} for f in self.faults],
        }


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


def _section(data: Dict[str, Any], key: str, path: pathlib.Path) -> Dict[str, Any]:
    value = data.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f'{path}: {key} must be a mapping, got {type(value).__name__}')
    return value


def _defaults(params_file: Optional[StrPath]
              ) -> Tuple[Any, Dict[str, Any], Dict[str, Any], Dict[str, Dict[str, Any]]]:
    """Defaults from the ROS parameter file: plant set and overrides, reference, designs."""
    plant_node = node_parameters('plant_sim', params_file)
    ref, _ = split_known(node_parameters('reference_generator', params_file),
                         ReferenceParams)
    designs = {name: split_known(node_parameters(f'{name}_controller', params_file), cls)[0]
               for name, cls in DESIGNS.items()}
    plant_over, _ = split_known(plant_node, PlantParams)
    return plant_node.get('plant', 'paper'), plant_over, ref, designs


def load_scenario(name_or_path: StrPath, params_file: Optional[StrPath] = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    name_or_path : str or path
        A shipped scenario's name or a YAML file.
    params_file : path, optional
        The ROS parameter file holding the defaults (``config/hover.yaml``).

    Raises
    ------
    ConfigError
        Naming the file and the key that is wrong.

    """
    path = resolve_scenario_path(name_or_path)
    data = read_yaml(path)
    unknown = sorted(map(str, set(data) - set(SCENARIO_KEYS)))
    if unknown:
        raise ConfigError(f'{path}: unknown key {unknown[0]!r}; allowed: '
                          f'{", ".join(SCENARIO_KEYS)}')
    try:
        plant_set, plant_over, ref, defaults = _defaults(params_file)
        name = data.get('name', path.stem)
        if not isinstance(name, str):
            raise ConfigError(f'{path}: name must be a string, got {name!r}')
        description = data.get('description', '')
        if not isinstance(description, str):
            raise ConfigError(f'{path}: description must be a string')
        figure = data.get('figure', 0)
        if isinstance(figure, bool) or not isinstance(figure, int):
            raise ConfigError(f'{path}: figure must be an integer, got {figure!r}')
        sim = from_mapping(SimParams, {k: data[k] for k in ('dt', 'duration') if k in data},
                           'the scenario')
        plant_set = data.get('plant', plant_set)
        if not isinstance(plant_set, str) or plant_set not in PLANT_PRESETS:
            raise ConfigError(f'{path}: plant must be one of {sorted(PLANT_PRESETS)}, '
                              f'got {plant_set!r}')
        base = asdict(PLANT_PRESETS[plant_set])
        base.update(plant_over)
        base.update(_section(data, 'plant_overrides', path))
        plant = from_mapping(PlantParams, base, 'plant_overrides')
        reference = from_mapping(ReferenceParams, {**ref, **_section(data, 'reference', path)},
                                 'reference')
        designs = {name: from_mapping(cls, {**defaults[name], **_section(data, name, path)},
                                      name) for name, cls in DESIGNS.items()}
        raw_faults = data.get('faults')
        raw_faults = [] if raw_faults is None else raw_faults
        if not isinstance(raw_faults, list):
            raise ConfigError(f'{path}: faults must be a list, got {type(raw_faults).__name__}')
        faults: List[ActuatorFault] = []
        for i, spec in enumerate(raw_faults):
            if not isinstance(spec, dict):
                raise ConfigError(f'{path}: faults[{i}] must be a mapping, got '
                                  f'{type(spec).__name__}')
            try:
                fault = parse_fault(spec, plant.input_limit, duration=sim.duration,
                                    limit_mode=plant.input_limit_mode)
            except FaultSpecError as exc:
                raise ConfigError(f'{path}: faults[{i}].{exc}') from None
            if any(f.actuator == fault.actuator for f in faults):
                raise ConfigError(f'{path}: faults[{i}].actuator: u{fault.actuator} already '
                                  f'has a fault; at most one per actuator')
            faults.append(fault)
    except ParameterError as exc:
        raise ConfigError(f'{path}: {exc}') from None
    return Scenario(name=name, description=description, sim=sim, plant_set=plant_set,
                    plant=plant, reference=reference, faults=tuple(faults), figure=figure,
                    source=str(path), **designs)

"""A run's configuration, resolved once: parameter files, a scenario and ``-p`` overrides.

Every value every node of a loop uses is decided here, in one place, before any node
starts; the nodes are handed the result as a ROS parameter file (:meth:`RunConfig.write`)
and never read a scenario themselves.  Precedence, lowest first, for each parameter of
each node:

1. the node's default (its table in :mod:`hover_afsmc.core.node_params`);
2. the package's ``config/hover.yaml``;
3. the user's parameter files, in the order given (a ``/**`` section reaches every node
   that has the parameter, ``/**/NODE`` or ``NODE`` one node);
4. the scenario (``config/scenarios/NAME.yaml`` or a file): it states what differs;
5. ``-p`` overrides (``name:=value`` for every node that has it, ``node:name:=value`` for
   one).

Three rules tie the nodes of a loop together:

- the loop-wide values (:data:`~hover_afsmc.core.node_params.LOOP_WIDE`: ``dt``,
  ``timing_mode``, ``scenario``) are the plant's; another node given a different one is
  refused, naming both;
- a plant constant not given takes the value of the set named by ``plant``;
- each controller's model of the plant is the plant's own values unless its section (or
  the scenario's ``model_overrides``) says otherwise.
"""

from dataclasses import asdict, dataclass, field, fields
import pathlib
import re
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Set, Tuple
from typing import Union

import yaml

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.config import config_dir, ConfigError, parse_yaml_value, read_yaml
from hover_afsmc.core.controllers.registry import available_controllers, BUILTIN
from hover_afsmc.core.controllers.registry import design_class
from hover_afsmc.core.faults import ActuatorFault, FaultSpecError, parse_fault
from hover_afsmc.core.node_params import controller_node, LOOP_WIDE, NODE_TABLES, NodeParam
from hover_afsmc.core.node_params import PLANT_FIELDS
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams, rotor_force_limit
from hover_afsmc.core.params import from_mapping, ParameterError, PLANT_PRESETS
from hover_afsmc.core.params import PlantParams, ReferenceParams, SimParams
from hover_afsmc.core.scenario import read_scenario, Scenario, ScenarioFile, ScenarioSource

#: The package's nodes that are not part of a loop: their sections are theirs to check.
OUTSIDE_THE_LOOP = ('live_view',)
PLANT = 'plant_sim'
REFERENCE = 'reference_generator'
#: The duration of a run without one (a plant that runs until stopped), for the offline view.
DEFAULT_DURATION = SimParams().duration


@dataclass(frozen=True)
class Override:
    """One ``-p`` override: ``name:=value`` (every node that has it) or ``node:name:=value``."""

    name: str
    value: Any
    node: Optional[str] = None

    def __str__(self) -> str:
        """Return the override as it is written on a command line."""
        return f'-p {self.node + ":" if self.node else ""}{self.name}:={self.value!r}'


def parse_override(text: str) -> Override:
    """Parse ``[node:]name:=value``; the value is YAML, as rcl reads it.

    Raises
    ------
    ConfigError
        Naming the text.

    """
    head, sep, raw = text.partition(':=')
    if not sep or not head:
        raise ConfigError(f'-p {text}: expected name:=value or node:name:=value')
    node, _, name = head.rpartition(':')
    try:
        value = parse_yaml_value(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ConfigError(f'-p {text}: the value is not YAML ({exc.__class__.__name__})') \
            from None
    if node and node not in NODE_TABLES:
        raise ConfigError(f'-p {text}: no node {node!r}; the nodes are '
                          f'{", ".join(NODE_TABLES)}')
    return Override(name, value, node or None)


#: A ROS parameter file, its content as a mapping (``{'/**/NODE': {'ros__parameters':
#: {...}}}``, reported as ``parameters[i]``), or (name, content): a file already read.
ParamsSource = Union[StrPath, Mapping[str, Any], Tuple[str, Mapping[str, Any]]]


def _params_data(source: ParamsSource, index: int) -> Tuple[str, Mapping[str, Any]]:
    """Return the name and content of a parameter file, or of a mapping given as one."""
    if isinstance(source, Mapping):
        return f'parameters[{index}]', source
    if isinstance(source, tuple):
        return source
    path = pathlib.Path(source)
    return str(path), read_yaml(path)


def _sections(path: str, data: Mapping[str, Any]
              ) -> List[Tuple[Optional[str], Dict[str, Any]]]:
    """Return (node or None for ``/**``, values) of each section of a ROS parameter file."""
    out: List[Tuple[Optional[str], Dict[str, Any]]] = []
    for key, section in data.items():
        if not isinstance(key, str):
            raise ConfigError(f'{path}: section {key!r}: expected a node name such as '
                              '/**/plant_sim')
        if key == '/**':
            node: Optional[str] = None
        else:
            m = re.fullmatch(r'(?:/\*\*/|/)?([A-Za-z_][A-Za-z0-9_]*)', key)
            if m is None:
                raise ConfigError(f'{path}: section {key!r}: use /**/NODE, NODE or /** '
                                  '(a namespaced section would reach one loop only; '
                                  'run that loop with its own file)')
            node = m.group(1)
            if node in OUTSIDE_THE_LOOP:       # its own parameters, checked by that node
                continue
            if node not in NODE_TABLES:
                raise ConfigError(f'{path}: section {key!r}: no node {node!r}; the nodes '
                                  f'are {", ".join(NODE_TABLES)}')
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ConfigError(f'{path}: {key} has no ros__parameters mapping')
        values = section['ros__parameters'] or {}
        if not isinstance(values, dict):
            raise ConfigError(f'{path}: {key}.ros__parameters must be a mapping')
        out.append((node, dict(values)))
    return out


def read_params_file(source: ParamsSource) -> Dict[str, Dict[str, Any]]:
    """Return a ROS parameter file's values by node, its sections checked as resolve does.

    Parameters
    ----------
    source : path or mapping
        The file, or its content.

    Returns
    -------
    dict
        node name -> {parameter: value}; a ``/**`` section (every node) is the key ``/**``.

    Raises
    ------
    ConfigError
        Naming the file and the section that is wrong.

    """
    name, data = _params_data(source, 0)
    return {node or '/**': values for node, values in _sections(name, data)}


@dataclass
class _Layers:
    """The values of each node as the layers set them, and where each came from."""

    values: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    source: Dict[str, Dict[str, str]] = field(default_factory=dict)
    #: Loop-wide values given to one node other than the plant, by a user:
    #: (node, name) -> (value, source); each must agree with the plant's in the end.
    claims: Dict[Tuple[str, str], Tuple[Any, str]] = field(default_factory=dict)
    #: (node, name) set by a user (a parameter file, the scenario or -p), not the package.
    given: Set[Tuple[str, str]] = field(default_factory=set)
    #: The scenario's model_overrides (the controllers' model), with the file's name.
    model: Dict[str, Any] = field(default_factory=dict)
    model_source: str = ''

    def __post_init__(self) -> None:
        for node in NODE_TABLES:
            self.values.setdefault(node, {})
            self.source.setdefault(node, {})

    def set(self, node: str, name: str, value: Any, source: str, user: bool = True) -> None:
        """Set one value, checked against the node's table; ConfigError naming the source."""
        table = _table(node)
        if name not in table:
            raise ConfigError(f'{source}: {node} has no parameter {name!r}')
        try:
            value = _plain(table[name].check(_plain(value)))
        except ParameterError as exc:
            raise ConfigError(f'{source}: {node}: {exc}') from None
        if name in LOOP_WIDE and node != PLANT:
            if user:
                self.claims[(node, name)] = (value, source)
            return            # the loop's value is the plant's (_tie_the_loop)
        self.values[node][name] = value
        self.source[node][name] = source
        if user:
            self.given.add((node, name))

    def set_loop(self, name: str, value: Any, source: str) -> None:
        """Set a loop-wide value for the whole loop (a scenario, ``/**``, a bare ``-p``)."""
        self.set(PLANT, name, value, source)

    def get(self, node: str, name: str) -> Any:
        """Return the value set, or the table's default."""
        if name in self.values[node]:
            return self.values[node][name]
        return _table(node)[name].default


def _table(node: str) -> Dict[str, NodeParam]:
    return {p.name: p for p in NODE_TABLES[node]}


def _plain(value: Any) -> Any:
    """Return lists for tuples (as a ROS parameter holds them)."""
    if isinstance(value, tuple):
        return list(value)
    return value


def _apply_file(layers: _Layers, path: str, data: Mapping[str, Any], user: bool) -> None:
    for node, values in _sections(path, data):
        for name, value in values.items():
            if node is None:        # /**: every node that has the parameter, as rcl does
                _set_everywhere(layers, name, value, f'{path}: /**', user)
            else:
                layers.set(node, name, value, path, user)


def _apply_override(layers: _Layers, ov: Override) -> None:
    if ov.node:
        layers.set(ov.node, ov.name, ov.value, str(ov))
    else:
        _set_everywhere(layers, ov.name, ov.value, str(ov), True)


def _set_everywhere(layers: _Layers, name: str, value: Any, source: str, user: bool) -> None:
    """Set a value on every node that has the parameter (a loop-wide one once, the loop's)."""
    if name in LOOP_WIDE:
        layers.set(PLANT, name, value, source, user)
        return
    targets = [n for n in NODE_TABLES if name in _table(n)]
    if not targets:
        raise ConfigError(f'{source}: no node has a parameter {name!r}')
    for n in targets:
        layers.set(n, name, value, source, user)


def fault_text(fault: ActuatorFault) -> str:
    """Return a fault as one entry of the plant's ``faults`` parameter (a YAML mapping)."""
    spec: Dict[str, Any] = {'actuator': fault.actuator, 'mode': fault.mode.value}
    if fault.mode.value == 'loss_of_effectiveness':
        spec['effectiveness'] = fault.effectiveness
    if fault.stuck_at is not None:
        spec['stuck_at'] = fault.stuck_at
    spec['at'] = fault.at
    return '{' + ', '.join(f'{k}: {v!r}' if not isinstance(v, str) else f'{k}: {v}'
                           for k, v in spec.items()) + '}'


def parse_fault_entries(entries: Sequence[str], plant: PlantParams,
                        duration: Optional[float], force_limit: float = 0.0
                        ) -> Tuple[ActuatorFault, ...]:
    """Parse the plant's ``faults`` parameter: each entry a mapping of inject_fault's fields.

    ``force_limit`` (N) bounds a stuck force (:func:`~hover_afsmc.core.rig.rotor_force_limit`;
    0: the plant's input limit, if any).

    Raises
    ------
    FaultSpecError
        Naming the entry (``faults[i].field``); at most one fault per actuator.

    """
    out: List[ActuatorFault] = []
    for i, text in enumerate(e for e in entries if e.strip()):
        try:
            spec = parse_yaml_value(text)
        except yaml.YAMLError:
            raise FaultSpecError(f'faults[{i}]', f'not a YAML mapping: {text!r}') from None
        if not isinstance(spec, dict):
            raise FaultSpecError(f'faults[{i}]', f'must be a mapping such as "{{actuator: 2, '
                                                 f'mode: lock_in_place}}", got {text!r}')
        try:
            fault = parse_fault(spec, force_limit or plant.input_limit, duration=duration,
                                limit_mode=plant.input_limit_mode)
        except FaultSpecError as exc:
            raise FaultSpecError(f'faults[{i}].{exc.field}', str(exc).split(': ', 1)[1]) \
                from None
        if any(f.actuator == fault.actuator for f in out):
            raise FaultSpecError(f'faults[{i}].actuator', f'u{fault.actuator} already has a '
                                                          'fault; at most one per actuator')
        out.append(fault)
    return tuple(out)


def plant_from_values(values: Mapping[str, Any], given: Iterable[str]) -> PlantParams:
    """Return the plant constants: the set named by ``plant``, with the given fields replaced.

    Parameters
    ----------
    values : mapping
        ``plant`` and any fields of :class:`PlantParams` (lists for tuples).
    given : iterable of str
        The names whose value was set (the others take the set's value).

    Raises
    ------
    ParameterError
        Naming the field.

    """
    base = asdict(PLANT_PRESETS[values['plant']])
    base.update({k: values[k] for k in given if k in PLANT_FIELDS and k in values})
    return from_mapping(PlantParams, base, 'the plant constants')


class _ParamsDumper(yaml.SafeDumper):
    """A YAML dumper whose strings read back as strings in rcl's parameter parser too."""


def _ros_str(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    # rcl reads a plain scalar as a number where strtod takes it (``nan``, ``1e3``): quote.
    try:
        float(value)
        number = True
    except ValueError:
        number = False
    return dumper.represent_scalar('tag:yaml.org,2002:str', value,
                                   style="'" if number else None)


_ParamsDumper.add_representer(str, _ros_str)


@dataclass(frozen=True)
class RunConfig:
    """Every parameter of every node of a loop, resolved, and its typed view.

    Attributes
    ----------
    parameters : dict
        ``node -> {parameter: value}``: every parameter of every node, complete.
    scenario : Scenario
        The same values as the core's dataclasses (the offline simulator runs it).
    sources : dict
        What was resolved: ``package``, ``params_files``, ``scenario``, ``overrides``.
    origin : dict
        ``node -> {parameter: where its value came from}`` for the values not at their
        default.

    """

    parameters: Dict[str, Dict[str, Any]]
    scenario: Scenario
    sources: Dict[str, Any]
    origin: Dict[str, Dict[str, str]]

    def node(self, name: str) -> Dict[str, Any]:
        """Return the parameters of node ``name`` (a copy)."""
        return dict(self.parameters[name])

    def is_given(self, node: str, name: str) -> bool:
        """Tell whether a user set this value (a file, the scenario or -p), not a default."""
        src = self.origin.get(node, {}).get(name)
        return src is not None and src not in ('default', self.sources['package'])

    def file_text(self) -> str:
        """Return the ROS parameter file of every node (``/**/NODE: ros__parameters``)."""
        head = ['# Every parameter of every hover_afsmc node, resolved by hover_params from:']
        head += [f'#   {line}' for line in self.describe_sources()]
        head += ['# Pass it to each node: --ros-args --params-file THIS_FILE', '']
        body = yaml.dump({f'/**/{n}': {'ros__parameters': v}
                          for n, v in self.parameters.items()}, Dumper=_ParamsDumper,
                         sort_keys=False, default_flow_style=None, width=99)
        return '\n'.join(head) + body

    def write(self, path: StrPath) -> pathlib.Path:
        """Write :meth:`file_text` to ``path`` (its directory is created); return the path."""
        p = pathlib.Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(self.file_text())
        return p

    def describe_sources(self) -> List[str]:
        """Return one line per source, lowest precedence first."""
        s = self.sources
        lines = [f'package defaults: {s["package"]}']
        lines += [f'parameter file: {f}' for f in s['params_files']]
        if s['scenario']:
            lines.append(f'scenario: {s["scenario"]}')
        lines += [f'override: {o}' for o in s['overrides']]
        return lines

    def as_dict(self) -> Dict[str, Any]:
        """Return the whole configuration as plain data (run context, bag metadata)."""
        return {'parameters': self.parameters, 'sources': self.sources,
                'scenario_parameters': self.scenario.as_dict()}


def resolve(scenario: Optional[ScenarioSource] = None,
            params_files: Sequence[ParamsSource] = (), overrides: Sequence[Override] = (),
            package: bool = True) -> RunConfig:
    """Resolve a run's configuration (module docstring: the precedence).

    Parameters
    ----------
    scenario : str, path or mapping, optional
        A shipped scenario's name, a YAML file, or a scenario file's content.
    params_files : sequence of path, mapping or (name, mapping)
        The user's ROS parameter files (or their contents, named or not), lowest
        precedence first.
    overrides : sequence of Override
        ``-p`` overrides, in order (:func:`parse_override`).
    package : bool
        Start from the package's ``config/hover.yaml``.

    Raises
    ------
    ConfigError
        One line naming the file, the scenario or the override, and the parameter.

    """
    layers = _Layers()
    pkg = config_dir() / 'hover.yaml'
    if package:
        _apply_file(layers, str(pkg), read_yaml(pkg), user=False)
    names = []
    for i, f in enumerate(params_files):
        name, data = _params_data(f, i)
        names.append(name)
        _apply_file(layers, name, data, user=True)
    sc_file: Optional[ScenarioFile] = (read_scenario(scenario) if scenario is not None
                                       else None)
    if sc_file is not None:
        _apply_scenario(layers, sc_file)
    for ov in overrides:
        _apply_override(layers, ov)
    _tie_the_loop(layers)
    config = _typed(layers, sc_file)
    params = {n: {p.name: layers.get(n, p.name) for p in NODE_TABLES[n]} for n in NODE_TABLES}
    sources = {'package': str(pkg) if package else '', 'params_files': names,
               'scenario': str(sc_file.path) if sc_file else '',
               'overrides': [str(o) for o in overrides]}
    return RunConfig(params, config, sources, {n: dict(s) for n, s in layers.source.items()})


def _apply_scenario(layers: _Layers, sc: ScenarioFile) -> None:
    """Apply the scenario's layer: each section checked as its dataclass, with the file's name."""
    src = str(sc.path)
    try:
        layers.set_loop('scenario', sc.name, src)
        if sc.dt is not None:
            layers.set_loop('dt', sc.dt, src)
        if sc.duration is not None:
            layers.set(PLANT, 'duration', sc.duration, src)
        if sc.plant is not None:
            layers.set(PLANT, 'plant', sc.plant, src)
        plant_set = layers.get(PLANT, 'plant')
        # Each section is built as its dataclass over the lower layers, so that a bad value
        # is named as the scenario file has it.
        plant = from_mapping(PlantParams, {**asdict(PLANT_PRESETS[plant_set]),
                                           **_given_fields(layers, PLANT, PlantParams),
                                           **sc.plant_overrides}, 'plant_overrides')
        for name in sc.plant_overrides:
            layers.set(PLANT, name, getattr(plant, name), src)
        from_mapping(PlantParams, {**asdict(plant), **sc.model_overrides}, 'model_overrides')
        layers.model, layers.model_source = dict(sc.model_overrides), src
        if sc.rig is not None:
            layers.set_loop('rig', sc.rig, src)
        below = _fields_of(layers, PLANT, RigParams)
        try:
            rig = from_mapping(RigParams, {**below, **sc.rig_overrides}, 'rig_overrides')
        except ParameterError:
            # A check across stages (the bias, the map's slope) that the layers below fail
            # on their own is theirs to name, not the scenario's.
            try:
                from_mapping(RigParams, below, PLANT)
            except ParameterError as exc:
                raise ConfigError(f'{_blame(layers, PLANT, below)}: {exc}') from None
            raise
        for name in sc.rig_overrides:
            if name == 'rig':
                raise ParameterError("rig_overrides: give the rig itself as 'rig: hardware'")
            layers.set(PLANT, name, getattr(rig, name), src)
        ref = from_mapping(ReferenceParams, {**_fields_of(layers, REFERENCE, ReferenceParams),
                                             **sc.reference}, 'reference')
        for name in sc.reference:
            layers.set(REFERENCE, name, getattr(ref, name), src)
        for c in available_controllers():
            node, cls = controller_node(c), design_class(c)
            design = from_mapping(cls, {**_fields_of(layers, node, cls), **sc.designs[c]}, c)
            for name in sc.designs[c]:
                layers.set(node, name, getattr(design, name), src)
        duration = sc.duration if sc.duration is not None else DEFAULT_DURATION
        sim = from_mapping(SimParams, {'dt': layers.get(PLANT, 'dt'), 'duration': duration},
                           'the scenario')
        if sc.faults is not None:
            texts = []
            for i, spec in enumerate(sc.faults):
                try:
                    limit = rotor_force_limit(plant, rig, layers.get(PLANT, 'max_rotor_force'))
                    texts.append(fault_text(parse_fault(
                        spec, limit, duration=sim.duration,
                        limit_mode=plant.input_limit_mode)))
                except FaultSpecError as exc:
                    raise ConfigError(f'{src}: faults[{i}].{exc}') from None
            layers.set(PLANT, 'faults', texts or [''], src)
    except ParameterError as exc:
        raise ConfigError(f'{src}: {exc}') from None


def _fields_of(layers: _Layers, node: str, cls: Any) -> Dict[str, Any]:
    return {f.name: layers.get(node, f.name) for f in fields(cls)}


def _given_fields(layers: _Layers, node: str, cls: Any) -> Dict[str, Any]:
    """Return the fields of ``cls`` that some layer set on ``node`` (the rest: the set's)."""
    return {f.name: layers.values[node][f.name] for f in fields(cls)
            if f.name in layers.values[node]}


def _tie_the_loop(layers: _Layers) -> None:
    """Loop-wide values are the plant's; the plant's constants and each controller's model."""
    for (node, name), (value, source) in layers.claims.items():
        loop = layers.get(PLANT, name)
        if value != loop:
            raise ConfigError(
                f'{source}: {node} has {name} = {value!r} but plant_sim has {loop!r} '
                f'({layers.source[PLANT].get(name, "its default")}); a loop has one {name}: '
                'give it to plant_sim or to every node (/**)')
    for name in LOOP_WIDE:
        for node in NODE_TABLES:
            if node != PLANT and name in _table(node):
                layers.values[node][name] = layers.get(PLANT, name)
                layers.source[node][name] = layers.source[PLANT].get(name, 'default')
    given = _given_fields(layers, PLANT, PlantParams)
    try:
        plant = plant_from_values({'plant': layers.get(PLANT, 'plant'), **given}, given)
    except ParameterError as exc:
        raise ConfigError(f'{_blame(layers, PLANT, given)}: {exc}') from None
    for name in PLANT_FIELDS:
        layers.values[PLANT][name] = _plain(getattr(plant, name))
    for node in map(controller_node, available_controllers()):
        # Its model of the rig: the plant's stages unless its section says otherwise.
        for name in CONTROLLER_RIG_FIELDS:
            if (node, name) not in layers.given and name not in LOOP_WIDE:
                layers.values[node][name] = layers.get(PLANT, name)
                layers.source[node][name] = layers.source[PLANT].get(name, 'default')
        own = {n for (nd, n) in layers.given if nd == node and n in PLANT_FIELDS}
        if (node, 'plant') in layers.given:      # a set of its own: its model starts there
            base = asdict(PLANT_PRESETS[layers.get(node, 'plant')])
        else:
            base = asdict(plant)
            layers.values[node]['plant'] = layers.get(PLANT, 'plant')
            layers.source[node]['plant'] = layers.source[PLANT].get('plant', 'default')
            for name in PLANT_FIELDS:
                layers.source[node].setdefault(name, layers.source[PLANT].get(name, 'default'))
        base.update(layers.model)
        base.update({n: layers.values[node][n] for n in own})
        try:
            model = from_mapping(PlantParams, base, f"{node}'s model of the plant")
        except ParameterError as exc:
            raise ConfigError(f'{_blame(layers, node, own) or layers.model_source}: '
                              f'{exc}') from None
        for name in PLANT_FIELDS:
            layers.values[node][name] = _plain(getattr(model, name))


def _blame(layers: _Layers, node: str, names: Iterable[str]) -> str:
    """Return the source of the last-set value among ``names`` of ``node``."""
    srcs = [layers.source[node][n] for n in names if n in layers.source[node]]
    return srcs[-1] if srcs else 'the defaults'


def _typed(layers: _Layers, sc: Optional[ScenarioFile]) -> Scenario:
    """Build the core's dataclasses from the resolved values."""
    def build(node: str, cls: Any) -> Any:
        vals = _fields_of(layers, node, cls)
        try:
            return from_mapping(cls, vals, node)
        except ParameterError as exc:
            raise ConfigError(f'{_blame(layers, node, vals)}: {exc}') from None

    plant = build(PLANT, PlantParams)
    duration = float(layers.get(PLANT, 'duration'))
    try:
        sim = SimParams(dt=float(layers.get(PLANT, 'dt')),
                        duration=duration if duration > 0 else DEFAULT_DURATION)
    except ParameterError as exc:
        raise ConfigError(f'{_blame(layers, PLANT, ("dt", "duration"))}: {exc}') from None
    try:
        # A fault beyond a shortened run never fires: allowed (the plant says so at start).
        rig = build(PLANT, RigParams)
        faults = parse_fault_entries(layers.get(PLANT, 'faults'), plant, None, rotor_force_limit(
            plant, rig, layers.get(PLANT, 'max_rotor_force')))
    except FaultSpecError as exc:
        raise ConfigError(f'{layers.source[PLANT].get("faults", "faults")}: {exc}') from None
    names = available_controllers()
    designs = {c: build(controller_node(c), design_class(c)) for c in names}
    models = tuple((c, build(controller_node(c), PlantParams)) for c in names)
    rig_models = []
    for c in names:
        own = {n: layers.get(controller_node(c), n) for n in CONTROLLER_RIG_FIELDS}
        model = from_mapping(RigParams, {**asdict(rig), **own}, controller_node(c))
        if model != rig:
            rig_models.append((c, model))
    return Scenario(
        name=sc.name if sc else str(layers.get(PLANT, 'scenario')),
        description=sc.description if sc else '', sim=sim,
        plant_set=str(layers.get(PLANT, 'plant')), plant=plant,
        reference=build(REFERENCE, ReferenceParams), faults=faults,
        figure=sc.figure if sc else 0, source=str(sc.path) if sc else '',
        models=tuple((c, m) for c, m in models if m != plant), rig=rig,
        rig_models=tuple(rig_models), designs=tuple(
            (c, d) for c, d in designs.items() if c not in BUILTIN),
        **{c: d for c, d in designs.items() if c in BUILTIN})


def load_scenario(name_or_path: StrPath, params_file: Optional[StrPath] = None) -> Scenario:
    """Load and validate a scenario over the package's defaults (and a parameter file).

    Parameters
    ----------
    name_or_path : str or path
        A shipped scenario's name or a YAML file.
    params_file : path, optional
        A ROS parameter file of the user's, below the scenario in precedence.

    Raises
    ------
    ConfigError
        Naming the file and the key that is wrong.

    """
    return resolve(name_or_path, [params_file] if params_file else []).scenario

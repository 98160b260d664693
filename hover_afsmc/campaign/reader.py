"""Reading a campaign file: every key checked, the extremes and first samples built."""

from dataclasses import replace
import math
import pathlib
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from hover_afsmc.campaign.sampling import campaign_fault, fault_of, sample
from hover_afsmc.campaign.spec import Campaign, CAMPAIGN_KEYS, CampaignError, Distribution
from hover_afsmc.campaign.spec import DISTRIBUTIONS, FAULT_FIELDS, MAX_SAMPLES, NAMESPACES
from hover_afsmc.campaign.spec import PLANT_NUMERIC, Quantity, RIG_MISMATCH_FIELDS, RIG_NUMERIC
from hover_afsmc.core._types import StrPath
from hover_afsmc.core.config import config_dir, ConfigError, read_yaml_text
from hover_afsmc.core.controllers import available_controllers, RegistryError
from hover_afsmc.core.controllers.registry import parse_controllers
from hover_afsmc.core.faults import FaultMode, FaultSpecError
from hover_afsmc.core.faults import parse_mode
from hover_afsmc.core.params import ParameterError, PlantParams, SimParams
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.core.scenario import Scenario


def campaign_dir() -> pathlib.Path:
    """Return the directory of the shipped campaign files (``config/campaigns``)."""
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
    data, text = read_yaml_text(path)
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


def params_file_path(path: pathlib.Path, name: Any) -> pathlib.Path:
    """Return a campaign's parameter file: absolute, beside the campaign, or under config/."""
    if not isinstance(name, str) or not name:
        raise _err(path, 'params_files', f'must be a list of file names, got {name!r}')
    p = pathlib.Path(name)
    for candidate in ([p] if p.is_absolute() else [path.parent / p, config_dir() / p]):
        if candidate.is_file():
            return candidate.resolve()
    raise _err(path, 'params_files', f'no file {name!r} (beside the campaign file or under '
                                     f'{config_dir()})')


def _base_scenario(path: pathlib.Path, data: Mapping[str, Any]
                   ) -> Tuple[Scenario, Tuple[pathlib.Path, ...], Tuple[str, ...]]:
    """Return the base scenario, resolved over the campaign's parameter files, and those.

    The files as paths, then their texts: each is read once, so that the text the campaign
    is hashed by is the text resolved.
    """
    sc = data.get('scenario', 'normal')
    if not isinstance(sc, str) or not sc:
        raise _err(path, 'scenario', f'must be a scenario name or a file, got {sc!r}')
    if sc.endswith(('.yaml', '.yml')) or '/' in sc:
        p = pathlib.Path(sc)
        if not p.is_absolute() and (path.parent / p).is_file():
            sc = str(path.parent / p)
    raw_files = data.get('params_files') or []
    if not isinstance(raw_files, list):
        raise _err(path, 'params_files', f'must be a list of file names, got {raw_files!r}')
    files = tuple(params_file_path(path, f) for f in raw_files)
    try:
        read = [read_yaml_text(f) for f in files]
    except ConfigError as exc:
        raise _err(path, 'params_files', str(exc)) from None
    raw = data.get('overrides') or []
    if not isinstance(raw, list) or not all(isinstance(o, str) for o in raw):
        raise _err(path, 'overrides', "must be a list of 'node:name:=value' strings")
    try:
        named = [(str(f), d) for f, (d, _) in zip(files, read)]
        base = resolve(sc, named, [parse_override(o) for o in raw]).scenario
        return base, files, tuple(t for _, t in read)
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
    base, params_files, params_text = _base_scenario(path, data)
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
    try:
        parse_controllers(ctrls)
    except RegistryError as exc:
        raise _err(path, 'controllers', str(exc)) from None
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
                    overrides=tuple(data.get('overrides') or ()),
                    params_files=tuple(str(f) for f in params_files),
                    params_text=params_text)
    if camp.size > MAX_SAMPLES:
        raise _err(path, 'samples', f'{camp.size} samples ({samples} per cell x '
                                    f'{camp.cells} cells) is more than {MAX_SAMPLES}')
    _check_bounds(camp, path)
    return camp


def _check_bounds(camp: Campaign, path: pathlib.Path) -> None:
    """Build the extremes of every quantity and the first samples: refuse what fails."""
    levels = camp.quantity('mismatch.level')
    scale = max(levels.dist.support()) if levels else 1.0
    base_fault = campaign_fault(camp)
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
                        fault_of(spec, camp.base)
                    except FaultSpecError as exc:
                        raise _err(path, f'vary: {q.name}', f'{v!r} with mode {mode}: {exc}') \
                            from None
    if camp.fault is not None:
        try:
            fault_of(dict(camp.fault), camp.base)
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


def _fault_modes(camp: Campaign, base: Optional[Dict[str, Any]]) -> List[Any]:
    q = camp.quantity('fault.mode')
    if q is not None:
        return [m for m in q.dist.values if parse_mode(m) is not FaultMode.NONE]
    return [base['mode']] if base and 'mode' in base else []


def describe(camp: Campaign) -> List[str]:
    """Return lines describing the campaign: base, controllers, samples, each quantity."""
    lines = [f'base scenario: {camp.base.name} ({camp.base.source or "resolved"}), '
             f'{camp.base.sim.duration:g} s at dt = {camp.base.sim.dt:g} s',
             f'controllers: {", ".join(camp.controllers)}',
             f'samples: {camp.size} ({camp.samples} per cell x {camp.cells} cells), '
             f'seed {camp.seed}; {camp.runs} runs']
    base_fault = campaign_fault(camp)
    if base_fault:
        lines.append('base fault: ' + ', '.join(f'{k} {v}' for k, v in base_fault.items()))
    for q in camp.quantities:
        lines.append(f'{q.name}: {q.dist.describe()}')
    if camp.params_files:
        lines.append('parameter files: ' + ', '.join(camp.params_files))
    if camp.overrides:
        lines.append('overrides: ' + ' '.join(camp.overrides))
    note = settings_note(camp)
    if note:
        lines.append(note)
    return lines


#: The bench's controller settings (the retuned AFSMC, the volts of the output stage).
BENCH_SETTINGS = pathlib.Path('rigs') / 'hardware.yaml'


def settings_note(camp: Campaign) -> Optional[str]:
    """Say when the campaign runs one rig with the other rig's controller settings.

    The bench's settings are ``config/rigs/hardware.yaml``; the ideal rig's are the
    package's.  Returns None when the designs are those of the campaign's own rig.
    """
    bench_file = (config_dir() / BENCH_SETTINGS).resolve()
    if not bench_file.is_file():
        return None
    ours = {c: camp.base.controller_params(c) for c in camp.controllers}
    given = [pathlib.Path(f) for f in camp.params_files if pathlib.Path(f) != bench_file]
    overrides = [parse_override(o) for o in camp.overrides]
    try:
        sc = camp.base.source or camp.base.name
        bench = resolve(sc, [bench_file, *given], overrides).scenario
    except ConfigError:
        return None
    bench_designs = {c: bench.controller_params(c) for c in camp.controllers}
    if camp.base.rig.hardware and ours != bench_designs:
        return ('note: this campaign runs the hardware rig with controller settings other '
                f"than the bench's ({BENCH_SETTINGS}): the ideal rig's, unless a parameter "
                f'file of its own sets them; add params_files: [{BENCH_SETTINGS}] to run '
                'the bench as it is tuned')
    if camp.base.rig.hardware or ours != bench_designs:
        return None
    if len(given) == len(camp.params_files):
        # Without the bench's file the plain configuration is the campaign's own: ours.
        return None
    plain = resolve(sc, given, overrides).scenario
    if bench_designs != {c: plain.controller_params(c) for c in camp.controllers}:
        return ("note: this campaign runs the ideal rig with the bench's controller "
                f'settings ({BENCH_SETTINGS})')
    return None

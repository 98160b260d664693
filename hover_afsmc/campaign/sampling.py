"""A campaign's samples, each rebuilt from (seed, index) alone, and their batches."""

from dataclasses import asdict, replace
import zlib
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from hover_afsmc.campaign.spec import Campaign, PLANT_NUMERIC, Sample
from hover_afsmc.core.faults import ActuatorFault, FaultMode, FaultSpecError
from hover_afsmc.core.faults import parse_fault, parse_mode
from hover_afsmc.core.metrics import SETTLE_TIME
from hover_afsmc.core.controllers import available_controllers
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS
from hover_afsmc.core.scenario import Scenario


def campaign_fault(camp: Campaign) -> Optional[Dict[str, Any]]:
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


def fault_of(spec: Dict[str, Any], sc: Scenario) -> Optional[ActuatorFault]:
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
        spec = campaign_fault(camp) or {}
        spec.update(fault_vals)
        sc_for_fault = replace(base, plant=plant)
        fault = fault_of(spec, sc_for_fault)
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


def scenario_parameters(sc: Scenario) -> Dict[str, Any]:
    """Return the plant, models and faults of a sample's scenario as plain data."""
    d = sc.as_dict()
    return {'plant': d['plant'], 'models': d['models'], 'faults': d['faults'],
            'rig': asdict(sc.rig)}

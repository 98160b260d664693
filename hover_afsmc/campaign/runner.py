"""A batch of a campaign's samples on the engine: one row of metrics per run."""

from dataclasses import replace
import math
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from hover_afsmc.campaign.sampling import mismatch_size, onset_in_transient, sample
from hover_afsmc.campaign.spec import Campaign, MODE_NAMES, Sample
from hover_afsmc.core.engine import BatchResult, Run, run_batch as run_engine
from hover_afsmc.core.faults import FaultMode
from hover_afsmc.core.metrics import BAND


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


def _run_group(camp: Campaign, samples: Sequence[Sample]
               ) -> Dict[Tuple[int, str], Dict[str, Any]]:
    """Run samples that share the rig stages as one engine batch; rows by (index, controller)."""
    dt = samples[0].scenario.sim.dt
    runs: List[Run] = []
    mains: List[Tuple[Sample, str, int, int]] = []      # sample, controller, run, twin run
    for s in samples:
        traced = s.index < camp.traces
        for c in camp.controllers:
            r = len(runs)
            fault = s.fault
            if fault is not None:
                # The twin's own metrics use the faulty run's window: its healthy RMS.
                runs.append(Run(s.scenario, c, healthy=r + 1, traced=traced))
                runs.append(Run(s.scenario.healthy(), c, onset=fault.at, traced=False))
            else:
                runs.append(Run(s.scenario, c, traced=traced))
            mains.append((s, c, r, r + 1 if fault is not None else -1))
    res = run_engine(runs, stride=int(round(camp.trace_dt / dt)), single=False)
    m = {k: (v.max(axis=1) if v.ndim == 2 else v) for k, v in res.metrics.items()}
    div = res.diverged_at
    out: Dict[Tuple[int, str], Dict[str, Any]] = {}
    for s, c, r, twin in mains:
        values = dict(s.values)
        bad = bool(div[r] >= 0)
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
            'settled_rms': float(m['settled_rms_post'][r]),
            'settled_peak': float(m['settled_peak_post'][r]),
            'peak_error': float(m['peak_post'][r]),
            'effort_rms': float(m['effort_rms_all'][r]),
            'force_peak': float(m['force_peak_all'][r]),
            'diverged': bad, 'diverged_at': float(div[r]) * dt if bad else math.nan,
        })
        if twin >= 0:
            row.update({'dev_rms': float(m['dev_rms'][r]), 'dev_peak': float(m['dev_peak'][r]),
                        'recovery': float(m['recovery_time'][r]),
                        'healthy_settled_rms': float(m['settled_rms_post'][twin]),
                        'healthy_diverged': bool(div[twin] >= 0)})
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
        row.update(_trace_columns(res, r, twin >= 0))
        out[(s.index, c)] = row
    return out


def _trace_columns(res: BatchResult, run: int, has_twin: bool) -> Dict[str, Any]:
    """Return a row's decimated trace columns (float32 precision), None if not traced."""
    if run not in res.traced:
        return {'trace_phi': None, 'trace_theta': None, 'trace_psi': None, 'trace_dev': None}
    col = res.traced.index(run)
    ang = res.traces['x'][:, col, 0::2].astype(np.float32)
    dev = res.traces['dev'][:, col, 0].astype(np.float32)
    return {'trace_phi': ang[:, 0].tolist(), 'trace_theta': ang[:, 1].tolist(),
            'trace_psi': ang[:, 2].tolist(), 'trace_dev': dev.tolist() if has_twin else None}

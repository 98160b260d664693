"""Tracking metrics of a run, and of a faulty run against the same controller's healthy run.

All inputs are arrays over steps; angles in rad, forces in N, time in s.  The report
tables convert to degrees.
"""

import math

import numpy as np

#: Recovery band (rad): after a fault, the run has recovered once the deviation from the
#: healthy run stays inside +-RECOVERY_BAND on every axis until the end.  0.1 deg is a
#: twentieth of the 2 deg reference, about the encoder resolution of the Hover.
RECOVERY_BAND = math.radians(0.1)

#: Settling allowance (s) after a reference step, excluded from the "settled" error.
SETTLE_TIME = 1.0

AXES = ('roll', 'pitch', 'yaw')


def window_mask(t, t0=None, t1=None):
    """Boolean mask of samples with t0 <= t < t1 (None = open)."""
    m = np.ones(len(t), dtype=bool)
    if t0 is not None:
        m &= t >= t0 - 1e-12
    if t1 is not None:
        m &= t < t1 - 1e-12
    return m


def error_stats(t, err, mask=None, dt=None):
    """RMS, IAE and peak of an error signal per axis.

    Parameters
    ----------
    t : ndarray, shape (N,)
    err : ndarray, shape (N, A)
    mask : ndarray of bool, shape (N,), optional
    dt : float, optional
        Step for the IAE integral; inferred from ``t`` if omitted.

    Returns
    -------
    dict of ndarray, shape (A,)
        ``rms`` (same unit as err), ``iae`` (unit s), ``peak`` (max |err|).
        NaN for an empty window.

    """
    if mask is None:
        mask = np.ones(len(t), dtype=bool)
    e = np.asarray(err)[mask]
    if dt is None:
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    if len(e) == 0:
        nan = np.full(np.shape(err)[1], np.nan)
        return {'rms': nan, 'iae': nan, 'peak': nan}
    return {'rms': np.sqrt(np.mean(e * e, axis=0)), 'iae': np.sum(np.abs(e), axis=0) * dt,
            'peak': np.max(np.abs(e), axis=0)}


def settled_mask(t, edges, settle=SETTLE_TIME):
    """Mask of samples not within ``settle`` s after any reference step in ``edges``."""
    m = np.ones(len(t), dtype=bool)
    for te in edges:
        m &= ~((t >= te - 1e-12) & (t < te + settle))
    return m


def recovery_time(t, deviation, t_fault, band=RECOVERY_BAND):
    """Time after ``t_fault`` until |deviation| stays inside ``band`` on every axis.

    Parameters
    ----------
    t : ndarray (N,)
    deviation : ndarray (N, A), rad
    t_fault : float, s
    band : float, rad

    Returns
    -------
    float
        s; 0 if the deviation never leaves the band; ``inf`` if it is outside the band
        at the end of the run (never recovered).

    """
    after = t >= t_fault - 1e-12
    outside = np.any(np.abs(deviation) > band, axis=1) & after
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    if last == len(t) - 1:
        return math.inf
    return float(t[last + 1] - t_fault)


def run_metrics(traj, healthy=None, t_fault=None, edges=()):
    """Every metric of one run, as a flat dict (angles in rad, forces in N).

    Parameters
    ----------
    traj : Trajectory
    healthy : Trajectory, optional
        The same controller on the same scenario without faults.
    t_fault : float, optional
        Fault onset (s); windows "pre" and "post" split there (whole run if None).
    edges : sequence of float
        Reference step times, for the settled error.

    """
    t = traj.t
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    err = traj.ref - traj.x[:, 0::2]
    out = {'controller': traj.controller, 'scenario': traj.scenario,
           'exit_reason': traj.exit_reason.value, 'duration': float(len(t) * dt)}
    windows = {'all': window_mask(t)}
    if t_fault is not None:
        windows['pre'] = window_mask(t, None, t_fault)
        windows['post'] = window_mask(t, t_fault, None)
    settled = settled_mask(t, edges)
    for wname, mask in windows.items():
        for kind, m in (('', mask), ('settled_', mask & settled)):
            stats = error_stats(t, err, m, dt)
            for stat, values in stats.items():
                for axis, v in zip(AXES, values):
                    out[f'{kind}{stat}_{wname}_{axis}'] = float(v)
        u_rms = np.sqrt(np.mean(traj.u[mask] ** 2)) if mask.any() else math.nan
        out[f'effort_rms_{wname}'] = float(u_rms)
        out[f'effort_int_{wname}'] = float(np.sum(traj.u[mask] ** 2) * dt)
    if healthy is not None and t_fault is not None and len(t):
        # Pair the samples by step (a recorded run may miss some), not by row.
        k_run = np.rint(t / dt).astype(np.int64)
        k_h = np.rint(healthy.t / dt).astype(np.int64)
        common, i_run, i_h = np.intersect1d(k_run, k_h, return_indices=True)
        dev = traj.x[i_run, 0::2] - healthy.x[i_h, 0::2]
        tc = common * dt
        post = window_mask(tc, t_fault, None)
        stats = error_stats(tc, dev, post, dt)
        for stat, values in stats.items():
            for axis, v in zip(AXES, values):
                out[f'dev_{stat}_{axis}'] = float(v)
        out['recovery_time'] = recovery_time(tc, dev, t_fault)
    return out

"""Tracking metrics of a run, and of a faulty run against the same controller's healthy run.

All inputs are arrays over steps; angles in rad, forces in N, time in s.  The report
tables convert to degrees.  docs/paper.md ("Metrics") defines each one for users.
"""

import math
from typing import Any, Dict, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:     # for the annotations only: this module stays light
    from hover_afsmc.core.simulator import Trajectory

#: The one tolerance band (rad) of every metric and claim: "tracks" is a settled RMS
#: error below it, "recovered" a deviation from the healthy run back inside it.  0.1 deg
#: is a twentieth of the 2 deg reference, about the encoder resolution of the Hover.
BAND: float = math.radians(0.1)

#: Settling allowance (s) after a reference step, excluded from the "settled" error and
#: from the recovery test.
SETTLE_TIME: float = 1.0

AXES: Tuple[str, str, str] = ('roll', 'pitch', 'yaw')

#: Sample times (s), or any float array over the samples.
_Times = npt.NDArray[np.floating[Any]]
#: A mask over the samples.
_Mask = npt.NDArray[np.bool_]


def error_stats(t: _Times, err: npt.ArrayLike, mask: Optional[_Mask] = None,
                dt: Optional[float] = None) -> Dict[str, npt.NDArray[np.float64]]:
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
    e = np.asarray(err, dtype=float).T
    if dt is None:
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return _axis_stats(e[:, mask] if mask is not None else e, dt)


def _axis_stats(e: npt.NDArray[np.float64], dt: float) -> Dict[str, npt.NDArray[np.float64]]:
    """:func:`error_stats` of an error by axis, shape (A, n): NaN for n = 0."""
    if e.shape[1] == 0:
        nan = np.full(e.shape[0], np.nan)
        return {'rms': nan, 'iae': nan, 'peak': nan}
    # Each axis's samples side by side in memory: the reductions run along contiguous
    # rows, several times faster than down the columns of (n, A).
    e = np.ascontiguousarray(e)
    ae = np.abs(e)
    return {'rms': np.sqrt(np.mean(e * e, axis=1)), 'iae': np.sum(ae, axis=1) * dt,
            'peak': np.max(ae, axis=1)}


def _window(t: _Times, t0: Optional[float] = None, t1: Optional[float] = None) -> slice:
    """Return the samples of sorted times with t0 <= t < t1 (None = open) as a slice."""
    start = 0 if t0 is None else int(np.searchsorted(t, t0 - 1e-12, side='left'))
    end = len(t) if t1 is None else int(np.searchsorted(t, t1 - 1e-12, side='left'))
    return slice(start, max(start, end))


def settled_mask(t: _Times, edges: Sequence[float], settle: float = SETTLE_TIME) -> _Mask:
    """Mask of samples not within ``settle`` s after any reference step in ``edges``."""
    return ~step_windows(t, edges, None, settle)


def step_windows(t: _Times, edges: Sequence[float], t0: Optional[float] = None,
                 settle: float = SETTLE_TIME) -> _Mask:
    """Mask of samples in [edge, edge + settle) for the edges after ``t0`` (all if None)."""
    m = np.zeros(len(t), dtype=bool)
    for te in edges:
        if t0 is None or te > t0 + 1e-12:
            m |= (t >= te - 1e-12) & (t < te + settle - 1e-12)
    return m


def recovery_time(t: _Times, deviation: _Times, t_fault: float, edges: Sequence[float] = (),
                  band: float = BAND, settle: float = SETTLE_TIME) -> float:
    """Time after ``t_fault`` until the deviation from the healthy run is back in the band.

    The samples in the ``settle`` s after each reference step later than the fault are
    left out: there the faulty run's step transient may differ from the healthy one's
    (reported as the step-transient peak), which is not the fault's own effect.  If the
    deviation comes back inside the band within such a window, the step hides when the
    fault's transient ended: the recovery is put at the end of that window (an upper
    bound).

    Parameters
    ----------
    t : ndarray (N,), s
    deviation : ndarray (N, A), rad
    t_fault : float, s
    edges : sequence of float
        Reference step times (s).
    band, settle : float
        rad, s.

    Returns
    -------
    float
        s; 0 if the deviation never leaves the band outside the windows; ``inf`` if it is
        outside at the end of the run (never recovered).

    """
    after = t >= t_fault - 1e-12
    windows = step_windows(t, edges, t_fault, settle)
    outside = np.any(np.abs(deviation) > band, axis=1) & after & ~windows
    last = int(np.nonzero(outside)[0][-1]) if outside.any() else -1
    return recovery_from_last(t, last, t_fault, edges, settle)


def recovery_from_last(t: _Times, last: int, t_fault: float, edges: Sequence[float] = (),
                       settle: float = SETTLE_TIME) -> float:
    """:func:`recovery_time` from the index of the last sample out of the band (-1: none).

    The index counts only samples after the fault and outside the step windows; a
    streaming computation (the fault sweep) keeps it instead of the whole deviation.
    """
    if last < 0:
        return 0.0
    if last == len(t) - 1:
        return math.inf
    t_back = float(t[last + 1])
    for te in edges:
        if te > t_fault + 1e-12 and te - 1e-12 <= t_back < te + settle - 1e-12:
            t_back = te + settle
    return t_back - t_fault


def run_metrics(traj: 'Trajectory', healthy: Optional['Trajectory'] = None,
                t_fault: Optional[float] = None, edges: Sequence[float] = (),
                settle: float = SETTLE_TIME, band: float = BAND) -> Dict[str, Any]:
    """Every metric of one run, as a flat dict (angles in rad, forces in N).

    Parameters
    ----------
    traj : Trajectory
    healthy : Trajectory, optional
        The same controller on the same scenario without faults.
    t_fault : float, optional
        Fault onset (s); windows "pre" and "post" split there (whole run if None).
    edges : sequence of float
        Reference step times, for the settled error and the recovery.
    settle : float
        The settling allowance (s) left out after each step (:data:`SETTLE_TIME`).
    band : float
        The band (rad) of the recovery (:data:`BAND`).

    Returns
    -------
    dict
        ``{kind}{stat}_{window}_{axis}`` for kind '' or 'settled_', stat rms/iae/peak,
        window all/pre/post; ``ref_peak_{axis}`` (max |y_d|); ``effort_rms_*``,
        ``effort_int_*``; ``force_peak_*`` (max commanded |u|) and ``applied_peak_*`` (max
        applied |f|); with a healthy run
        ``dev_{rms,iae,peak}_{axis}`` after the fault, ``dev_fault_peak_*`` (from the fault
        to the next reference step), ``dev_step_peak_*`` (in the settle windows of later
        steps) and ``recovery_time`` (:func:`recovery_time`).

    """
    t = traj.t
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    err = (traj.ref - traj.x[:, 0::2]).T          # by axis, (3, N)
    out: Dict[str, Any] = {
        'controller': traj.controller, 'scenario': traj.scenario,
        'exit_reason': traj.exit_reason.value, 'duration': float(len(t) * dt)}
    for axis, v in zip(AXES, np.abs(traj.ref).max(axis=0) if len(t) else [math.nan] * 3):
        out[f'ref_peak_{axis}'] = float(v)
    # The windows are spans of the (sorted) samples: slices, not masks to gather by.
    windows = {'all': _window(t)}
    if t_fault is not None:
        windows['pre'] = _window(t, None, t_fault)
        windows['post'] = _window(t, t_fault, None)
    settled = settled_mask(t, edges, settle)
    u_sq = (traj.u * traj.u).sum(axis=1)
    u_peak = np.abs(traj.u).max(axis=1) if len(t) else u_sq
    f_peak = np.abs(traj.f).max(axis=1) if len(t) else u_sq
    for wname, span in windows.items():
        part = err[:, span]
        for kind, e in (('', part), ('settled_', part[:, settled[span]])):
            stats = _axis_stats(e, dt)
            for stat, values in stats.items():
                for axis, v in zip(AXES, values):
                    out[f'{kind}{stat}_{wname}_{axis}'] = float(v)
        count = span.stop - span.start
        total = float(u_sq[span].sum())
        out[f'effort_rms_{wname}'] = math.sqrt(total / (4 * count)) if count else math.nan
        out[f'effort_int_{wname}'] = total * dt
    for wname, span in windows.items():
        some = span.stop > span.start
        out[f'force_peak_{wname}'] = float(u_peak[span].max()) if some else math.nan
        out[f'applied_peak_{wname}'] = float(f_peak[span].max()) if some else math.nan
    if healthy is not None and t_fault is not None and len(t):
        if np.array_equal(t, healthy.t):
            dev, tc = traj.x[:, 0::2] - healthy.x[:, 0::2], t
        else:
            # Pair the samples by step (a recorded run may miss some), not by row.
            k_run = np.rint(t / dt).astype(np.int64)
            k_h = np.rint(healthy.t / dt).astype(np.int64)
            common, i_run, i_h = np.intersect1d(k_run, k_h, return_indices=True)
            dev = traj.x[i_run, 0::2] - healthy.x[i_h, 0::2]
            tc = common * dt
        by_axis = dev.T
        post = _window(tc, t_fault, None)
        later = [te for te in edges if te > t_fault + 1e-12]
        fault = _window(tc, t_fault, later[0] if later else None)
        steps = post.start + np.nonzero(step_windows(tc[post], edges, t_fault, settle))[0]
        parts = {'': by_axis[:, post], 'fault_': by_axis[:, fault],
                 'step_': by_axis[:, steps]}
        for kind, e in parts.items():
            stats = _axis_stats(e, dt)
            for stat, values in stats.items():
                if kind and stat != 'peak':
                    continue
                for axis, v in zip(AXES, values):
                    out[f'dev_{kind}{stat}_{axis}'] = float(v)
        out['recovery_time'] = recovery_time(tc, dev, t_fault, edges, band, settle)
    return out


#: The metrics :class:`MetricStream` streams, each named as :func:`run_metrics` names it
#: (with ``t_fault`` the run's window start): per axis (``NAME_{axis}``) or one value.
STREAMED_PER_AXIS: Tuple[str, ...] = (
    'rms_post', 'peak_post', 'settled_rms_post', 'settled_peak_post', 'dev_rms', 'dev_peak')
STREAMED_SCALAR: Tuple[str, ...] = ('effort_rms_all', 'force_peak_all', 'recovery_time')


class MetricStream:
    """The metrics of a batch of runs, accumulated one step at a time (no trajectory kept).

    Each metric is the one :func:`run_metrics` computes from the whole trajectory, with
    ``t_fault`` the row's window start and ``edges`` its reference steps: the error
    y_d - y over ``post`` (from the window start), the same with the settle window after
    each step left out, the command over the run, and for a row with a healthy twin the
    deviation from it over ``post`` and the recovery (:func:`recovery_time`).

    Parameters
    ----------
    dt : float
        s.
    n : int
        Steps of the run.
    ref : ndarray, shape (N, 3) or (N, B, 3)
        y_d per step (rad), shared or per row.
    edges : sequence of sequence of float
        Each row's reference step times (s).
    start : ndarray, shape (B,)
        Each row's window start (s).
    healthy : ndarray of int, shape (B,)
        Each row's twin row, -1 for none.
    band, settle : float
        rad, s (:data:`BAND`, :data:`SETTLE_TIME`).

    """

    def __init__(self, dt: float, n: int, ref: npt.NDArray[np.float64],
                 edges: Sequence[Sequence[float]], start: npt.NDArray[np.float64],
                 healthy: npt.NDArray[np.int64], band: float = BAND,
                 settle: float = SETTLE_TIME) -> None:
        b = len(start)
        self.dt, self.n, self.band, self.settle = dt, n, band, settle
        self.t = np.arange(n) * dt
        self.ref = ref
        self.edges = [list(e) for e in edges]
        self.start = np.asarray(start, dtype=float)
        keys: Dict[Tuple[float, ...], int] = {}
        self._edge_of = np.array([keys.setdefault(tuple(e), len(keys)) for e in self.edges])
        settled, in_win, latest = [], [], []
        for key in keys:
            settled.append(settled_mask(self.t, key, settle))
            last = np.full(n, -math.inf)
            for te in key:
                last[self.t >= te - 1e-12] = te
            latest.append(last)
            in_win.append(self.t < last + settle - 1e-12)
        # Per step and edge set: 1.0 where settled; the window of the latest step, its time.
        self._settled = np.array(settled, dtype=float).T
        self._in_win = np.array(in_win).T
        self._latest = np.array(latest).T
        self._one_edge_set = len(keys) == 1
        self.k0 = np.searchsorted(self.t, self.start - 1e-12, side='left').astype(float)
        self.sq, self.cnt = np.zeros((b, 3)), np.zeros(b)
        self.peak = np.zeros((b, 3))
        self.ssq, self.scnt = np.zeros((b, 3)), np.zeros(b)
        self.speak = np.zeros((b, 3))
        self.usq, self.upeak = np.zeros(b), np.zeros(b)
        self.healthy = np.asarray(healthy, dtype=np.int64)
        self.faulty = np.nonzero(self.healthy >= 0)[0]
        self.twin = self.healthy[self.faulty]
        f = len(self.faulty)
        self.k0_f, self.start_f = self.k0[self.faulty], self.start[self.faulty]
        self._edge_f = self._edge_of[self.faulty]
        self.dsq, self.dcnt = np.zeros((f, 3)), np.zeros(f)
        self.dpeak = np.zeros((f, 3))
        self.last_out = np.full(f, -1, dtype=np.int64)

    def update(self, k: int, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64]
               ) -> Optional[npt.NDArray[np.float64]]:
        """Take step k: states (B, 6), commands (B, 4); return |deviation| worst axis (F,)."""
        mag = self.update_block(k, x[:, None], u[:, None])
        return None if mag is None else mag[:, 0]

    def update_block(self, k0: int, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64]
                     ) -> Optional[npt.NDArray[np.float64]]:
        """Take steps k0 .. k0 + C - 1: states (B, C, 6), commands (B, C, 4).

        Returns the worst axis's |deviation| from the twin per step, (F, C), or None
        without twins.
        """
        # Windows as 0/1 factors: adding 0 leaves a sum as it is, and costs less than masks.
        c = x.shape[1]
        ks = np.arange(k0, k0 + c)
        ang = x[..., 0::2]
        ref = self.ref[k0:k0 + c]
        e = (ref[None] if ref.ndim == 2 else ref.transpose(1, 0, 2)) - ang
        ae = np.abs(e)
        pm = (ks >= self.k0[:, None]).astype(float)
        e2 = e * e
        self.sq += (e2 * pm[..., None]).sum(axis=1)
        self.cnt += pm.sum(axis=1)
        np.maximum(self.peak, (ae * pm[..., None]).max(axis=1), out=self.peak)
        s_k = self._settled[k0:k0 + c]
        w = pm * (s_k[:, 0] if self._one_edge_set else s_k[:, self._edge_of].T)
        self.ssq += (e2 * w[..., None]).sum(axis=1)
        self.scnt += w.sum(axis=1)
        np.maximum(self.speak, (ae * w[..., None]).max(axis=1), out=self.speak)
        self.usq += (u * u).sum(axis=2).sum(axis=1)
        np.maximum(self.upeak, np.abs(u).max(axis=(1, 2)), out=self.upeak)
        if not len(self.faulty):
            return None
        dev = ang[self.faulty] - ang[self.twin]
        pf = (ks >= self.k0_f[:, None]).astype(float)
        ad = np.abs(dev)
        self.dsq += (dev * dev * pf[..., None]).sum(axis=1)
        self.dcnt += pf.sum(axis=1)
        np.maximum(self.dpeak, (ad * pf[..., None]).max(axis=1), out=self.dpeak)
        mag = ad.max(axis=2)
        out = (mag > self.band) & (pf > 0.0)
        win, latest = self._in_win[k0:k0 + c], self._latest[k0:k0 + c]
        if self._one_edge_set:
            win, latest = win[:, 0], latest[:, 0]
        else:
            win, latest = win[:, self._edge_f].T, latest[:, self._edge_f].T
        out &= ~(win & (latest > self.start_f[:, None] + 1e-12))
        seen = out.any(axis=1)
        last = k0 + c - 1 - np.argmax(out[:, ::-1], axis=1)
        self.last_out[seen] = last[seen]
        return mag

    def result(self, diverged_at: npt.NDArray[np.int64], steps: Optional[int] = None
               ) -> Dict[str, npt.NDArray[np.float64]]:
        """Return the metrics by name: (B, 3) for :data:`STREAMED_PER_AXIS`, (B,) else.

        A row that diverged (``diverged_at`` >= 0) has NaN metrics, and so have the
        deviation and recovery of a row whose twin diverged; a row without a twin has NaN
        deviation and recovery.
        """
        steps = self.n if steps is None else steps
        b = len(self.start)
        bad = np.asarray(diverged_at) >= 0
        with np.errstate(invalid='ignore', divide='ignore'):
            out = {'rms_post': np.sqrt(self.sq / self.cnt[:, None]),
                   'peak_post': np.where(self.cnt[:, None] > 0, self.peak, math.nan),
                   'settled_rms_post': np.sqrt(self.ssq / self.scnt[:, None]),
                   'settled_peak_post': np.where(self.scnt[:, None] > 0, self.speak, math.nan),
                   'effort_rms_all': np.sqrt(self.usq / (4.0 * steps)),
                   'force_peak_all': self.upeak.copy()}
            dev_rms = np.sqrt(self.dsq / self.dcnt[:, None])
        dev = {'dev_rms': np.full((b, 3), math.nan), 'dev_peak': np.full((b, 3), math.nan),
               'recovery_time': np.full(b, math.nan)}
        t = self.t[:steps]
        for j, row in enumerate(self.faulty):
            if bad[row] or bad[self.twin[j]]:
                continue
            dev['dev_rms'][row] = dev_rms[j]
            dev['dev_peak'][row] = np.where(self.dcnt[j] > 0, self.dpeak[j], math.nan)
            dev['recovery_time'][row] = recovery_from_last(
                t, int(self.last_out[j]), float(self.start_f[j]),
                self.edges[row], self.settle)
        out.update(dev)
        for v in out.values():
            v[bad] = math.nan
        return out

"""Builders of the plant's diagnostic messages: ``fault_status`` and ``loop_stats``.

Pure functions from values to a ``diagnostic_msgs/DiagnosticArray``: no node, no DDS.
"""

from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from hover_afsmc.core.faults import FaultMode
from hover_afsmc.interfaces import ROTOR_NAMES, TIME_ORIGIN_KEY

_LEVELS = {FaultMode.NONE: DiagnosticStatus.OK,
           FaultMode.LOSS_OF_EFFECTIVENESS: DiagnosticStatus.WARN,
           FaultMode.LOCK_IN_PLACE: DiagnosticStatus.ERROR}


def _stamp(msg: DiagnosticArray, stamp_ns: int) -> DiagnosticArray:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg


def _num(value: Optional[float], fmt: str) -> str:
    return '' if value is None else format(value, fmt)


def actuator_status(s: Dict) -> DiagnosticStatus:
    """One actuator's status from :meth:`FaultModel.status` (mode, lambda, stuck, since)."""
    mode = s['mode']
    d = DiagnosticStatus(name=f'plant_sim: actuator u{s["actuator"]} '
                              f'({ROTOR_NAMES[s["actuator"] - 1]})',
                         hardware_id='hover', level=_LEVELS[mode])
    d.message = mode.value
    if mode is FaultMode.LOSS_OF_EFFECTIVENESS:
        d.message += f' lambda={s["effectiveness"]:g}'
    if mode is FaultMode.LOCK_IN_PLACE:
        d.message += f' stuck at {s["stuck_at"]:.6g} N'
    if s['since'] is not None:
        d.message += f' since {s["since"]:.3f} s'
    if s['pending_at'] is not None:
        d.message += f'; a fault is scheduled at {s["pending_at"]:.3f} s'
    d.values = [KeyValue(key='mode', value=mode.value),
                KeyValue(key='effectiveness', value=f'{s["effectiveness"]:.17g}'),
                KeyValue(key='stuck_at', value=_num(s['stuck_at'], '.17g')),
                KeyValue(key='since', value=_num(s['since'], '.9g')),
                KeyValue(key='pending_at', value=_num(s['pending_at'], '.9g'))]
    return d


#: The name of the configuration status in ``fault_status``.
CONFIG_STATUS = 'plant_sim: configuration'


def fault_status(stamp_ns: int, actuators: List[Dict], *, started: bool,
                 watchdog_active: bool, watchdog_timeout: float, step: int, dt: float,
                 mode: str, time_origin_ns: Optional[int], error: Optional[str] = None,
                 config: Optional[Dict[str, str]] = None) -> DiagnosticArray:
    """Build ``fault_status``: one status per actuator, the watchdog, the plant's clock.

    Parameters
    ----------
    stamp_ns : int
        Header stamp: the stamp of the plant's current step (ns).
    actuators : list of dict
        :meth:`hover_afsmc.core.faults.FaultModel.status`.
    started, watchdog_active : bool
    watchdog_timeout : float
        s.
    step : int
        The plant's step k; plant time is k dt.
    dt : float
        s.
    mode : str
        The timing mode.
    time_origin_ns : int or None
        The stamp of step 0 (ns): a stamp minus it is plant time.  None before the start
        of a realtime run, whose origin is the ROS time of its first step.
    error : str, optional
        Why the plant stopped (divergence).
    config : dict, optional
        The loop's configuration as the plant runs it (scenario, timing mode, dt, plant
        set, rig, the unit of rotor_command): a node that joins the loop checks its own
        against it.

    """
    arr = _stamp(DiagnosticArray(), stamp_ns)
    arr.status = [actuator_status(s) for s in actuators]
    wd = DiagnosticStatus(name='plant_sim: command watchdog', hardware_id='hover')
    active = watchdog_active and started
    if active:
        wd.level = DiagnosticStatus.ERROR
        wd.message = (f'no command for more than {watchdog_timeout * 1e3:g} ms: '
                      'safe input 0 N on every rotor')
    else:
        wd.level = DiagnosticStatus.OK
        wd.message = 'commands arriving' if started else 'waiting for a controller'
    wd.values = [KeyValue(key='active', value=str(active).lower())]
    arr.status.append(wd)
    clock = DiagnosticStatus(name='plant_sim: plant time', hardware_id='hover',
                             level=DiagnosticStatus.OK,
                             message=f'step {step}, t = {step * dt:.3f} s ({mode})')
    clock.values = [KeyValue(key='step', value=str(step)),
                    KeyValue(key='plant_time', value=f'{step * dt:.9g}'),
                    KeyValue(key=TIME_ORIGIN_KEY, value=_num(time_origin_ns, 'd')),
                    KeyValue(key='timing_mode', value=mode)]
    arr.status.append(clock)
    if config is not None:
        cfg = DiagnosticStatus(name=CONFIG_STATUS, hardware_id='hover',
                               level=DiagnosticStatus.OK,
                               message=', '.join(f'{k} {v}' for k, v in config.items()))
        cfg.values = [KeyValue(key=k, value=str(v)) for k, v in config.items()]
        arr.status.append(cfg)
    if error:
        arr.status.append(DiagnosticStatus(name='plant_sim: state', hardware_id='hover',
                                           level=DiagnosticStatus.ERROR, message=error))
    return arr


def loop_stats(stamp_ns: int, stats: Dict[str, Any]) -> DiagnosticArray:
    """Build ``loop_stats`` from :meth:`LoopSamples.summary` (plus window figures).

    WARN when fewer than 99 % of the ticks were fresh or a tick overran (caught up).
    """
    arr = _stamp(DiagnosticArray(), stamp_ns)
    status = DiagnosticStatus(name='plant_sim: realtime loop', hardware_id='hover')
    overruns = stats.get('overruns', 0)
    status.level = DiagnosticStatus.OK if stats['fresh_share'] > 0.99 and not overruns \
        else DiagnosticStatus.WARN
    status.message = (f'last {stats.get("window_s", 0.0):.1f} s: '
                      f'{stats["achieved_rate_hz"]:.1f} Hz, p99 period '
                      f'{stats["period_p99_ms"]:.3f} ms, fresh '
                      f'{stats["fresh_share"] * 100:.2f} %')
    if overruns:
        status.message += (f', {overruns} overrun(s) caught up {stats["overrun_steps"]} '
                           f'steps, longest {stats["overrun_max_ms"]:.0f} ms')
    status.values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                     for k, v in stats.items()]
    arr.status = [status]
    return arr


def loop_config(msg) -> Optional[Dict[str, str]]:
    """Return the plant's configuration from a fault_status message, or None."""
    for s in msg.status:
        if s.name == CONFIG_STATUS:
            return {kv.key: kv.value for kv in s.values}
    return None


#: What every node of a loop must share with the plant: a node that differs refuses to run.
MUST_AGREE = ('timing_mode', 'dt', 'rig')


def config_mismatch(own: Dict[str, str], plant: Dict[str, str]) -> Optional[str]:
    """Return one line naming what a node's configuration has that the plant's has not.

    ``own`` and ``plant`` as :func:`loop_config` reads them (strings).  Only the values of
    :data:`MUST_AGREE` count; None when they agree.
    """
    diff = [f'{k} {own[k]} (the plant runs {plant[k]})' for k in MUST_AGREE
            if k in own and k in plant and own[k] != plant[k]]
    if not diff:
        return None
    return ('this node has ' + ', '.join(diff) + ': start it with the parameters the plant '
            'has (the same parameter file)')


def time_origin(msg) -> Optional[int]:
    """Return the plant's time origin (ns) from a fault_status message, or None."""
    for s in msg.status:
        for kv in s.values:
            if kv.key == TIME_ORIGIN_KEY:
                try:
                    return int(kv.value)
                except ValueError:
                    return None
    return None

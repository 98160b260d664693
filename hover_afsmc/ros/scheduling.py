"""Real-time scheduling of a node process: SCHED_FIFO for every thread, DDS ones included."""

import os


def priority_for(value: int, mode: str) -> int:
    """Return the priority to apply: ``value`` in realtime mode, 0 (normal) in lockstep.

    The lockstep loop runs flat out, and a real-time class process that never sleeps
    would starve the rest of the machine.
    """
    return value if mode == 'realtime' else 0


def apply_priority(priority: int, logger) -> bool:
    """Put every thread of this process in SCHED_FIFO at ``priority``; True if done.

    Threads created later (by the DDS layer) inherit the policy from the thread that
    creates them.  Without the privilege (``ulimit -r``, ``rtprio`` in limits.conf, or
    CAP_SYS_NICE) the process keeps normal scheduling and one warning says so.
    """
    if priority <= 0:
        return False
    try:
        param = os.sched_param(priority)
        tids = [int(t) for t in os.listdir('/proc/self/task')]
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
    except (AttributeError, OSError) as exc:
        logger.warning(f'could not set SCHED_FIFO priority {priority} ({exc}); running with '
                       'normal scheduling.  Allow it with an rtprio limit (docs/realtime.md) '
                       'or set realtime_priority to 0.')
        return False
    logger.info(f'SCHED_FIFO priority {priority} on {len(tids)} threads')
    return True

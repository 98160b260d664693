"""A synthetic load of the kind a busy machine has, to run beside tests and benchmarks.

``python bench/load.py [--busy 3] [--spawn-rate 20] [--disk-mb 8] [--seconds S]`` starts,
at normal priority: ``--busy`` processes that spin the CPU, a disk writer that writes
``--disk-mb`` MB and fsyncs it in a loop, and a steady stream of short-lived processes
(``--spawn-rate`` per second).  It runs until killed (or ``--seconds``), then stops all
of them.  ``with_load()`` does the same from Python, as a context manager.

``--profile`` names a whole load instead (:data:`PROFILES`): ``load`` is the default
above; ``heavy-disk`` is a lab machine copying data or building: three busy processes, a
writer of 256 MB in 1 MB blocks with an fsync at the end (``dd bs=1M count=256
conv=fsync``) in a loop without a pause, and short-lived Python processes back to back;
``cpu`` is the same without the disk writer, to tell what the disk adds.
"""

import argparse
import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import time

BUSY = 'while True:\n    pass\n'
DISK = '''
import os, sys, time
path, size, pause = sys.argv[1], int(sys.argv[2]) * 1024 * 1024, float(sys.argv[3])
block = os.urandom(1024 * 1024)
while True:
    with open(path, 'wb') as fh:
        for _ in range(size // len(block)):
            fh.write(block)
        fh.flush()
        os.fsync(fh.fileno())
    time.sleep(pause)
'''
SPAWN = '''
import subprocess, sys, time
period = 1.0 / float(sys.argv[1]) if float(sys.argv[1]) > 0 else 0.0
command = [sys.executable, '-c', 'pass'] if sys.argv[2] == 'python' else \\
    ['/bin/sh', '-c', 'echo spawned > /dev/null']
while True:
    t0 = time.monotonic()
    subprocess.run(command)
    time.sleep(max(0.0, period - (time.monotonic() - t0)))
'''

#: The loads by name: keyword arguments of :func:`with_load`.
PROFILES = {
    'none': dict(busy=0, spawn_rate=0, disk_mb=0),
    'load': dict(busy=3, spawn_rate=20.0, disk_mb=8),
    'cpu': dict(busy=3, spawn_rate=-1, disk_mb=0, spawn='python'),
    'heavy-disk': dict(busy=3, spawn_rate=-1, disk_mb=256, disk_pause=0.0, spawn='python'),
}
#: What each profile is, in a few words (the benchmarks print it).
PROFILE_TEXT = {
    'none': 'no load',
    'load': '3 busy, 8 MB + fsync every 50 ms, 20 shell spawns/s',
    'cpu': '3 busy, Python spawns back to back',
    'heavy-disk': '3 busy, 256 MB + fsync in a loop, Python spawns back to back',
}


def _die_with_parent():
    """Ask the kernel to kill this child when its parent dies (a killed benchmark)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG


def _start(*args):
    return subprocess.Popen([sys.executable, '-c', *args], preexec_fn=_die_with_parent)


@contextlib.contextmanager
def with_load(busy=3, spawn_rate=20.0, disk_mb=8, disk_pause=0.05, spawn='shell'):
    """Run the synthetic load while the body runs.

    ``spawn_rate`` < 0 starts the short-lived processes back to back; ``spawn`` is
    ``shell`` (``/bin/sh -c echo``) or ``python`` (an interpreter that starts and exits).
    """
    tmp = tempfile.mkdtemp(prefix='hover_load_')
    procs = [_start(BUSY) for _ in range(busy)]
    if disk_mb > 0:
        procs.append(_start(DISK, os.path.join(tmp, 'disk.bin'), str(disk_mb),
                            str(disk_pause)))
    if spawn_rate != 0:
        procs.append(_start(SPAWN, str(max(0.0, spawn_rate)), spawn))
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()
        with contextlib.suppress(OSError):
            os.remove(os.path.join(tmp, 'disk.bin'))
        with contextlib.suppress(OSError):
            os.rmdir(tmp)


def profile_load(name):
    """Return :func:`with_load` of the profile ``name`` (a key of :data:`PROFILES`)."""
    return with_load(**PROFILES[name])


def main(argv=None):
    """Run the load until killed or for --seconds."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--profile', choices=sorted(PROFILES),
                   help='a whole load by name (the other options are then ignored)')
    p.add_argument('--busy', type=int, default=3, help='CPU-spinning processes')
    p.add_argument('--spawn-rate', type=float, default=20.0,
                   help='short processes per s (< 0: back to back)')
    p.add_argument('--disk-mb', type=int, default=8, help='MB written and fsynced per round')
    p.add_argument('--seconds', type=float, default=0.0, help='0: until killed')
    args = p.parse_args(argv)
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    load = profile_load(args.profile) if args.profile else \
        with_load(args.busy, args.spawn_rate, args.disk_mb)
    with load:
        end = time.monotonic() + args.seconds if args.seconds > 0 else float('inf')
        try:
            while not stop and time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == '__main__':
    sys.exit(main())

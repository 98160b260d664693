"""What a realtime loop in SCHED_FIFO costs the other programs: ros2 CLI commands, timed.

``python bench/bench_cli.py [--repeat 5]`` builds the package with colcon, then times
``ros2 topic list`` and ``ros2 param get /afsmc/plant_sim dt`` (as a user types them,
after ``source install/setup.bash``) with no loop running, beside a realtime loop at
normal scheduling (``realtime_priority:=0``), and beside one in SCHED_FIFO (the default).
Needs the ros2 command line (``make setup`` installs it where it can).
"""

import argparse
import os
import pathlib
import platform
import statistics
import sys
import tempfile
import time

from hover_afsmc.testing.workspace import build_workspace, ctrl_c, ros2_path, Shell
from hover_afsmc.testing.workspace import wait_for_text
from hover_afsmc.testing.probe import fresh_domain

COMMANDS = ('ros2 topic list', 'ros2 param get /afsmc/plant_sim dt')


def timed(shell, command, repeat):
    """Median and max wall time (s) of ``command`` over ``repeat`` runs."""
    times = []
    for _ in range(repeat):
        t0 = time.monotonic()
        shell.run(command, timeout=120)
        times.append(time.monotonic() - t0)
    return statistics.median(times), max(times)


def main(argv=None):
    """Time the commands in the three conditions and print them."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=5)
    args = p.parse_args(argv)
    if ros2_path() is None:
        print('bench_cli: the ros2 command line is not installed; nothing to measure')
        return 0
    print(f'# ros2 CLI beside a realtime loop, {platform.machine()}, {os.cpu_count()} cores, '
          f'{args.repeat} runs each, {time.strftime("%Y-%m-%d")}')
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        ws = build_workspace(tmp / 'ws')
        rows = []
        for label, priority in (('no loop', None), ('loop, normal scheduling', '0'),
                                ('loop, SCHED_FIFO (default)', '')):
            shell = Shell(ws, tmp / 'cwd', fresh_domain())
            proc = None
            if priority is not None:
                log = tmp / f'loop{priority or "fifo"}.log'
                extra = f' realtime_priority:={priority}' if priority else ''
                proc = shell.start('ros2 launch hover_afsmc hover.launch.py mode:=realtime '
                                   'duration:=-1 record:=false' + extra, log)
                wait_for_text(log, 'controller found', 60)
                time.sleep(2.0)
            try:
                shell.run('ros2 daemon stop', timeout=60)
                rows.append((label, [timed(shell, c, args.repeat) for c in COMMANDS]))
            finally:
                if proc is not None:
                    ctrl_c(proc)
                shell.stop_daemon()
    print(f'{"condition":30s} ' + ' '.join(f'{c:>36s}' for c in COMMANDS))
    for label, figures in rows:
        cells = ' '.join(f'{"median %.1f s, max %.1f s" % f:>36s}' for f in figures)
        print(f'{label:30s} {cells}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

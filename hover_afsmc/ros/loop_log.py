"""A loop node's log lines, written by a thread of their own: a tick never waits on the disk.

rclpy's logger writes a line (to the console, the log file under ``~/.ros/log`` and
``/rosout``) in the calling thread, holding the GIL: a write the kernel holds back (a
busy disk throttling the writers of dirty pages, for hundreds of milliseconds) stops
every Python thread of the process, the 1 kHz tick included.  :class:`LoopLog` only
queues the line; its thread writes it to stderr with ``os.write``, which lets the GIL go
while the disk is slow, in the console format of rcutils (``[LEVEL] [time] [name]: text``).
Those lines go to stderr only, not to ``~/.ros/log`` or ``/rosout``.
"""

import os
import queue
import threading
import time
from typing import Optional


class LoopLog:
    """A logger (``info``, ``warning``, ``error``) whose lines a thread writes to ``fd``.

    Parameters
    ----------
    name : str
        The logger's name, as rcutils prints it (``afsmc.plant_sim``).
    fd : int
        Where the lines go (2: stderr).

    """

    def __init__(self, name: str, fd: int = 2) -> None:
        self.name = name
        self._fd = fd
        self._lines: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name='loop log', daemon=True)
        self._thread.start()

    def info(self, text: str) -> None:
        """Queue an INFO line."""
        self._put('INFO', text)

    def warning(self, text: str) -> None:
        """Queue a WARN line."""
        self._put('WARN', text)

    def error(self, text: str) -> None:
        """Queue an ERROR line."""
        self._put('ERROR', text)

    def _put(self, level: str, text: str) -> None:
        ns = time.time_ns()
        self._lines.put(f'[{level}] [{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}] '
                        f'[{self.name}]: {text}\n')

    def _write(self) -> None:
        while True:
            line: Optional[str] = self._lines.get()
            if line is None:
                return
            data = line.encode()
            try:
                while data:
                    data = data[os.write(self._fd, data):]
            except OSError:
                pass        # stderr gone (a closed terminal): the line is lost, not the loop

    def close(self, timeout: float = 5.0) -> None:
        """Write every queued line (``timeout`` s at most), then end the thread."""
        self._lines.put(None)
        self._thread.join(timeout)

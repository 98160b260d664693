"""The plant node's run without ROS: the :class:`PlantPort` the timing drivers step.

:class:`PlantRun` holds the loop (the core's :class:`~hover_afsmc.core.stepper.LoopStepper`)
and what the node decides about it (:mod:`~hover_afsmc.nodes.plant_logic`): when it
starts, each step and its messages, the watchdog, the recorders, the fault requests,
``fault_status``'s fields and the drain at the end.  What it needs of ROS (the time,
timers, the graph, the writers, the exit) is the node's :class:`PlantIO`, so it runs in
a unit test without DDS (``test/test_plant_logic.py``).
"""

import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.stepper import LoopStepper
from hover_afsmc.nodes.plant_lockstep import LockstepDriver
from hover_afsmc.nodes.plant_logic import (answer_inject, Drain, FaultAnswer, Matched,
                                           PlantSetup, read_command, RecorderProgress,
                                           StartGate, StepWriter)
from hover_afsmc.nodes.plant_port import PlantIO
from hover_afsmc.nodes.plant_realtime import RealtimeDriver

#: The timing driver of each timing mode.
DRIVERS: Dict[str, Callable[[Any], Any]] = {'lockstep': LockstepDriver,
                                            'realtime': RealtimeDriver}


class PlantRun:
    """The plant's loop, its start, steps, recorders, faults and end; see the module docstring.

    Parameters
    ----------
    params : dict
        The plant's parameters by name; runtime ones change through :meth:`set_parameters`.
    setup : PlantSetup
        The run the parameters give.
    io : PlantIO
        The node: ROS time, timers, the graph, ``fault_status``, the exit.
    log : logger
        ``info``, ``warning``, ``error`` (in realtime one whose lines a thread writes).
    send : mapping of str to callable
        The writers of the step's topics, as :class:`StepWriter` takes them.

    """

    def __init__(self, params: Dict[str, Any], setup: PlantSetup, io: PlantIO, log: Any,
                 send: Mapping[str, Callable[[bytes], None]]) -> None:
        self.params, self.setup, self.io, self.log = params, setup, io, log
        self.mode = params['timing_mode']
        #: The plant side of the loop (state, step, clock): the core's, as offline.
        self.loop = LoopStepper(HoverPlant(setup.plant), FaultModel(), params['dt'],
                                rig=setup.rig)
        self.faults = self.loop.faults
        for fault in setup.faults:
            self.faults.schedule(fault)
        self.gate, self.drain = StartGate(self.mode == 'lockstep'), Drain()
        self.recorders = RecorderProgress()
        self.watchdog_active, self.malformed = False, 0
        self._status_version: Optional[int] = None
        self.driver: Any = DRIVERS[self.mode](self)
        self.out = StepWriter(self.loop, send, self.driver.state_published)

    # -- the PlantPort ------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """Tell whether the loop is stepping (started, not finished)."""
        return self.gate.started and not self.drain.finished

    def now_ns(self) -> int:
        """Return the ROS time now (ns): the clock of the realtime stamps."""
        return self.io.now_ns()

    def timer(self, period: float, callback: Callable[[], None]) -> Any:
        """Create a timer of ``period`` s."""
        return self.io.timer(period, callback)

    def cancel_timer(self, timer: Any) -> None:
        """End a timer made by :meth:`timer`."""
        self.io.cancel_timer(timer)

    def endpoints(self) -> frozenset:
        """Return the GIDs of the loop's matched readers and writers (a restart is new)."""
        return self.io.endpoints()

    def command_sources(self) -> List[str]:
        """Return the names of the nodes that publish rotor_command."""
        return self.io.command_sources()

    def publish_stats(self, stats: dict) -> None:
        """Publish loop_stats with these figures."""
        self.io.publish_stats(stats)

    def setting(self, name: str) -> Any:
        """Return the current value of a parameter (runtime ones change while running)."""
        return self.params[name]

    def slowest_recorder(self) -> Optional[Tuple[str, int]]:
        """Return (node name, steps behind) of the slowest recorder that reported, or None."""
        return self.recorders.slowest(self.loop.k)

    def set_watchdog(self, active: bool) -> None:
        """Note the watchdog's state, say so in the log and in fault_status."""
        if active == self.watchdog_active:
            return
        self.watchdog_active = active
        if active:
            self.log.warning(
                f'no command for {self.params["watchdog_timeout"] * 1e3:g} ms: applying the '
                'safe input (0 N on every rotor)')
        else:
            self.log.info('commands are back; watchdog released')
        self.publish_status()

    def publish_state(self) -> None:
        """Publish the state of step k, then clock (if on) and applied_thrust k - 1."""
        self.out.state()

    def step(self, command: Any) -> bool:
        """Step the loop on the command of step k; False once it diverged or is complete."""
        loop = self.loop
        self.out.stepped(loop.k, loop.step(command))
        if self.faults.version != self._status_version:
            self.status_due()
        if loop.diverged:
            self.out.applied()
            why = loop.why_diverged()
            self.drain.stop()
            self.log.error(why)
            self.publish_status(error=why)
            self._exit(diverged=True)
            return False
        if not self.drain.complete(loop.k, self.setup.steps):
            return True
        self.out.applied()
        self.log.info(f'run complete: {loop.k} steps, t = {loop.clock.time(loop.k):g} s')
        self.log.info('loop statistics: ' + self.driver.summary())
        self.publish_status()
        self.io.timer(0.01, self.stop_when_recorded)
        return False

    # -- what the node hands in -------------------------------------------------------
    def try_start(self, now: float, matched: Matched) -> bool:
        """Start stepping once the gate opens (``now`` monotonic s); True if it started."""
        start = self.gate.poll(now, matched, self.params['wait_for_subscribers'],
                               self.params['start_delay'])
        if start.say:
            self.log.info(start.say)
        if not start.go:
            return False
        self.driver.align()          # before the status: it carries the time origin
        self.log.info('controller found; stepping')
        self.publish_status()
        self.driver.start()
        return True

    def on_command(self, data: bytes) -> None:
        """Take a rotor command (raw CDR) and hand it to the timing mode; count a bad one."""
        cmd = read_command(data)
        if cmd is None:
            self.malformed += 1
        else:
            self.driver.on_command(self.loop.clock.step_of(cmd[0]), cmd[1])

    def on_progress(self, name: str, stamp_ns: int) -> None:
        """Note how far a recorder has written (record_progress: its name, its last state)."""
        if self.recorders.report(name, self.loop.clock.step_of(stamp_ns)):
            self.driver.progress()

    def recorders_present(self, names: Callable[[], Iterable[str]]) -> None:
        """Forget the recorders that left (``names``: who publishes record_progress now)."""
        if self.recorders.steps:
            self.recorders.keep(names())
            self.driver.progress()

    def set_parameters(self, values: Mapping[str, Any]) -> List[str]:
        """Take validated runtime parameters into use and say so; return the plant's ones."""
        names = sorted(n for n in values if n in self.params)
        self.params.update({n: values[n] for n in names})
        self.driver.parameters_changed(set(names))
        for name in names:
            self.log.info(f'{name} = {self.params[name]!r} from now on')
        return names

    def inject(self, fields: Sequence[Tuple[str, Any]]) -> FaultAnswer:
        """Service inject_fault: validate all fields, then schedule, or change nothing."""
        answer = answer_inject(fields, self.setup.force_limit,
                               self.loop.clock.time(self.loop.k),
                               self.setup.plant.input_limit_mode, self.setup.duration)
        if answer.fault is None:
            self.log.warning(answer.log)
            return answer
        self.faults.schedule(answer.fault)
        self.log.info(answer.log)
        self.publish_status()
        return answer

    def clear(self) -> str:
        """Service clear_faults: every actuator back to normal, pending faults dropped."""
        self.faults.clear()
        text = f'all actuators normal from t = {self.loop.clock.time(self.loop.k):.3f} s'
        self.log.info(text)
        self.publish_status()
        return text

    # -- status and the end -----------------------------------------------------------
    def status_due(self) -> None:
        """Timer or fault change: publish fault_status (realtime: after the next state)."""
        self.driver.defer(self.publish_status)

    def publish_status(self, error: Optional[str] = None) -> None:
        """Publish fault_status: the actuators, the watchdog, the plant's clock."""
        self._status_version = self.faults.version
        loop, started = self.loop, self.gate.started
        self.io.publish_status(
            stamp_ns=loop.clock.stamp_ns(loop.k), actuators=self.faults.status(),
            started=started, watchdog_active=self.watchdog_active,
            watchdog_timeout=self.params['watchdog_timeout'], step=loop.k, dt=loop.dt,
            mode=self.mode, error=error, config=self.setup.config,
            time_origin_ns=loop.clock.origin_ns if started or self.mode == 'lockstep' else None)

    def stop_when_recorded(self) -> None:
        """Exit once a recorder has the last state published (step k - 1), or after 30 s."""
        end = self.drain.poll(self.recorders.lag(self.loop.k), time.monotonic())
        if end.say:
            self.log.warning(end.say)
        if end.go:
            self.drain.stop()
            self._exit(diverged=False)

    def _exit(self, diverged: bool) -> None:
        """Exit once every reader has the last samples (ACK_TIMEOUT s at most a writer)."""
        self.io.exit(diverged, Drain.ACK_TIMEOUT)
        self.drain.acked()

    def shutdown_wait(self) -> Optional[float]:
        """Return how long a shutdown by a signal waits for the readers (s a writer), or None."""
        return self.drain.signal_wait()

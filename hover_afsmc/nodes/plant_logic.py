"""What the plant node decides and writes, without ROS: set-up, start, steps, recorders, end.

:class:`~hover_afsmc.nodes.plant_sim.PlantSim` reads the graph (the matched endpoints, the
recorders' ``record_progress``, the time) and the service requests, hands them to these
plain objects and does what they answer: start, publish, log, exit.  None of them imports
ROS, so each is tested without DDS (``test/test_plant_logic.py``).
"""

import math
from dataclasses import dataclass
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, NamedTuple, Optional
from typing import Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core._types import Decision
from hover_afsmc.core.faults import ActuatorFault, FAULT_FIELDS, FaultSpecError, parse_fault
from hover_afsmc.core.params import from_mapping, ParameterError, PlantParams
from hover_afsmc.core.plant import rotor_speeds
from hover_afsmc.core.rig import command_unit, RigParams, rotor_force_limit
from hover_afsmc.core.runconfig import parse_fault_entries, plant_from_values
from hover_afsmc.core.stepper import LoopStepper
from hover_afsmc.interfaces import AXIS_NAMES, ROTOR_NAMES
from hover_afsmc.recording.cdr import ClockWriter, JointStateWriter, try_read_joint_state


def loop_config(params: Mapping[str, Any], rig: RigParams) -> Dict[str, str]:
    """Return the loop's configuration as the plant publishes it in fault_status."""
    return {'scenario': params['scenario'] or '-', 'timing_mode': params['timing_mode'],
            'dt': f'{params["dt"]:.9g}', 'plant': params['plant'], 'rig': rig.rig,
            'rotor_command_unit': command_unit(rig), 'applied_thrust_unit': 'N'}


@dataclass(frozen=True)
class PlantSetup:
    """The plant's run as its parameters give it, checked once before the node starts.

    Attributes
    ----------
    duration : float or None
        Plant time of the run (s); None: no end.
    steps : int
        Steps of the run, ``duration / dt`` (0: no end).
    plant : PlantParams
        The plant's constants (11)-(17).
    rig : RigParams
        The bench's stages.
    force_limit : float
        The largest force a rotor produces (N), the bound of a stuck force.
    faults : tuple of ActuatorFault
        The faults the ``faults`` parameter schedules.
    config : dict of str
        What a joining node checks its own configuration against (``fault_status``).

    """

    duration: Optional[float]
    steps: int
    plant: PlantParams
    rig: RigParams
    force_limit: float
    faults: Tuple[ActuatorFault, ...]
    config: Dict[str, str]

    @classmethod
    def from_params(cls, p: Mapping[str, Any], given: Iterable[str]) -> 'PlantSetup':
        """Check the plant's parameters ``p`` (``given``: the names set) and build its run.

        Raises
        ------
        ParameterError, FaultSpecError
            One line naming the parameter (the node prefixes ``parameter``).

        """
        given = set(given)
        if p['scenario'] and 'faults' not in given:
            raise ParameterError(
                f"'scenario' ({p['scenario']!r}) is a label and loads nothing: write the "
                f"scenario's parameter file with `hover_params --scenario {p['scenario']} "
                f'--out FILE` and pass --params-file FILE to every node')
        duration = p['duration'] if p['duration'] > 0 else None
        plant = plant_from_values(p, given)
        rig = from_mapping(RigParams, {k: p[k] for k in RigParams.__dataclass_fields__},
                           'the rig')
        force_limit = rotor_force_limit(plant, rig, p['max_rotor_force'])
        faults = parse_fault_entries(p['faults'], plant, None, force_limit)
        steps = int(round(duration / p['dt'])) if duration else 0
        return cls(duration, steps, plant, rig, force_limit, faults, loop_config(p, rig))

    def warnings(self) -> List[str]:
        """Return a line for each scheduled fault that lies beyond the end of the run."""
        return [f'{f.describe()} lies beyond the end of the run ({self.duration:g} s): it '
                'will not happen' for f in self.faults if self.duration and f.at > self.duration]

    def banner(self, p: Mapping[str, Any]) -> str:
        """Return the node's first line: what runs, how, for how long."""
        what = f'scenario {p["scenario"]}' if p['scenario'] else f'plant set {p["plant"]}'
        return (f'{what}, {self.rig.rig} rig, {p["timing_mode"]} mode, dt {p["dt"] * 1e3:g} '
                f'ms, {"duration %g s" % self.duration if self.duration else "no end"}, '
                f'{len(self.faults)} scheduled fault(s); waiting for a controller')


def read_command(data: bytes) -> Optional[Tuple[int, npt.NDArray[np.float64]]]:
    """Decode a rotor_command: (stamp in ns, u shape (4,)), or None if malformed or not finite."""
    msg = try_read_joint_state(data)
    if msg is None or msg[3].size != 4 or not math.isfinite(sum(msg[3].tolist())):
        return None
    return msg[0], msg[3]


class StepWriter:
    """The messages of each step as CDR bytes, handed to the node's publishers in order.

    ``state`` k first, as it is what the controller waits for (on the hardware rig the
    sensors' state, which carries no torque, then ``true_state``); then ``clock`` k (if on)
    and ``applied_thrust`` k - 1, off the loop's critical path.

    Parameters
    ----------
    loop : LoopStepper
        The plant side of the loop: its step k, state, forces and stamps.
    send : mapping of str to callable
        ``publish(bytes)`` of ``state``, ``applied_thrust`` and, where published,
        ``true_state`` (hardware rig) and ``clock``.
    state_sent : callable
        Called with k right after ``state`` k went out (the timing driver notes it).

    """

    def __init__(self, loop: LoopStepper, send: Mapping[str, Callable[[bytes], None]],
                 state_sent: Callable[[int], None]) -> None:
        self.loop = loop
        self._send, self._true = send['state'], send.get('true_state')
        self._clock, self._applied_out = send.get('clock'), send['applied_thrust']
        self._state_sent = state_sent
        # Hot path: preallocated CDR buffers (see recording/cdr.py).
        self._state_cdr = JointStateWriter(AXIS_NAMES)
        self._applied_cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._clock_cdr = ClockWriter()
        self._no_torque = np.zeros(3)
        self._applied: Optional[Tuple[int, npt.NDArray[np.float64]]] = None

    def state(self) -> None:
        """Publish the state of the current step k, then clock (if on), applied_thrust."""
        loop = self.loop
        stamp = loop.clock.stamp_ns(loop.k)
        x = loop.x
        torques = loop.plant.torques(loop.f_prev)
        if self._true is None:
            self._send(self._state_cdr.serialize(stamp, x[0::2], x[1::2], torques))
        else:     # the Hover measures no torque: the sensors' state carries none
            y = loop.measure()
            self._send(self._state_cdr.serialize(stamp, y[0::2], y[1::2], self._no_torque))
        self._state_sent(loop.k)
        if self._true is not None:
            self._true(self._state_cdr.serialize(stamp, x[0::2], x[1::2], torques))
        if self._clock is not None:
            self._clock(self._clock_cdr.serialize(stamp))
        self.applied()

    def stepped(self, k: int, forces: npt.NDArray[np.float64]) -> None:
        """Keep the forces (N, shape (4,)) applied over step k for the next applied_thrust."""
        self._applied = (k, forces)

    def applied(self) -> None:
        """Publish the applied_thrust of the last step, if not yet published."""
        if self._applied is not None:
            k, f = self._applied
            self._applied = None
            self._applied_out(self._applied_cdr.serialize(
                self.loop.clock.stamp_ns(k), None, rotor_speeds(f, self.loop.plant.params), f))


class Matched(NamedTuple):
    """The plant's matched DDS endpoints, as counted when the start gate looks."""

    state_readers: int
    command_writers: int
    clock_readers: int


class StartGate:
    """Whether the plant starts stepping: once its readers and writers have been matched.

    Matched DDS endpoints, not graph entries: a matched reader gets step 0.  The loop wants
    ``wait_for_subscribers`` readers of ``state``, a writer of ``rotor_command`` and, in
    lockstep, a reader of ``clock`` (the reference generator, clocked by it); it starts
    once all have been matched for ``start_delay`` s.  While one is missing it says which,
    once a second after the first second.

    Parameters
    ----------
    lockstep : bool
        The timing mode is lockstep (the reference generator must listen to ``clock``).

    """

    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.started = False
        self._first_seen: Optional[float] = None
        self._waiting_since: Optional[float] = None
        self._logged = 0.0

    def missing(self, matched: Matched, wanted: int) -> List[str]:
        """Return what the loop still waits for (``wanted`` state readers), in words."""
        out = []
        if matched.state_readers < wanted:
            out.append(f'state readers ({matched.state_readers} of {wanted})')
        if matched.command_writers < 1:
            out.append('a controller (rotor_command)')
        if self.lockstep and matched.clock_readers < 1:
            out.append('the reference generator (clock)')
        return out

    def poll(self, now: float, matched: Matched, wanted: int, start_delay: float) -> Decision:
        """Look at the endpoints at ``now`` (monotonic s): go once to start, or wait.

        ``say`` is the waiting line to log, at most once a second.
        """
        if self.started:
            return Decision(False)
        missing = self.missing(matched, wanted)
        if missing:
            self._first_seen = None
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > 1.0 and now - self._logged > 1.0:
                self._logged = now
                return Decision(False, f'waiting {now - self._waiting_since:.0f} s for '
                                + ', '.join(missing))
            return Decision(False)
        if self._first_seen is None:
            self._first_seen = now
        if now - self._first_seen < start_delay:
            return Decision(False)
        self.started = True
        return Decision(True)


class RecorderProgress:
    """How far each recorder of the loop has written, by its node name (pure, no ROS).

    A recorder counts once it has reported (``record_progress``: its newest state's step)
    and as long as it publishes; one that joins a running loop is never waited for before
    its first report, and one that leaves is forgotten.  Lockstep holds the loop while
    the slowest one lags more than ``max_record_lag`` steps; the drain waits for it to
    have the last state (:meth:`lag`).
    """

    def __init__(self) -> None:
        self.steps: Dict[str, int] = {}

    def report(self, name: str, step: int) -> bool:
        """Note a report; True if that recorder moved on."""
        if step > self.steps.get(name, -1):
            self.steps[name] = step
            return True
        return False

    def keep(self, present: Iterable[str]) -> None:
        """Forget the recorders that no longer publish record_progress."""
        alive = set(present)
        for name in [n for n in self.steps if n not in alive]:
            del self.steps[name]

    def slowest(self, k: int) -> Optional[Tuple[str, int]]:
        """Return (name, steps behind step k - 1) of the slowest recorder, or None."""
        if not self.steps:
            return None
        name = min(self.steps, key=self.steps.__getitem__)
        return name, k - 1 - self.steps[name]

    def lag(self, k: int) -> int:
        """Return the steps the slowest recorder lags step k - 1 (0 without a recorder)."""
        slowest = self.slowest(k)
        return slowest[1] if slowest is not None else 0


class Drain:
    """The plant's end, a small state machine: running, recording, acking, done.

    The plant's exit ends the run, and its writers take unacknowledged samples with them.
    A run complete (its duration reached) is ``recording`` until the slowest recorder has
    the last state published, :attr:`RECORD_TIMEOUT` s at most; then, or at once on a
    divergence, ``acking`` (the node waits for every reader's acknowledgment,
    :attr:`ACK_TIMEOUT` s a writer) and ``done``.  A signal while running or recording
    waits :attr:`SIGNAL_ACK_TIMEOUT` s a writer instead.
    """

    RECORD_TIMEOUT = 30.0
    ACK_TIMEOUT = 5.0
    SIGNAL_ACK_TIMEOUT = 1.0

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.state = 'running'
        self._deadline = math.inf
        self._clock = clock          # monotonic s, read once: when the run ends

    @property
    def finished(self) -> bool:
        """Tell whether the loop no longer steps."""
        return self.state != 'running'

    def complete(self, k: int, steps: int) -> bool:
        """At step k of a run of ``steps`` (0: no end): True if it just ended."""
        if self.finished or not (steps and k >= steps):
            return False
        self.state = 'recording'
        self._deadline = self._clock() + self.RECORD_TIMEOUT
        return True

    def poll(self, lag: int, now: float) -> Decision:
        """While recording: go (stop) once the recorder ``lag`` is 0, or at the deadline."""
        if self.state != 'recording' or (lag > 0 and now <= self._deadline):
            return Decision(False)
        return Decision(True, f'the recorder lags {lag} steps after '
                        f'{self.RECORD_TIMEOUT:g} s; stopping anyway' if lag > 0 else None)

    def stop(self) -> None:
        """Stop the loop: the node now waits for the readers' acknowledgments."""
        if self.state not in ('acking', 'done'):
            self.state = 'acking'

    def acked(self) -> None:
        """Note that the readers acknowledged (or the wait timed out): the node exits."""
        self.state = 'done'

    def signal_wait(self) -> Optional[float]:
        """Return how long (s a writer) a signal's shutdown waits for readers, None if done."""
        return None if self.state in ('acking', 'done') else self.SIGNAL_ACK_TIMEOUT


class FaultAnswer(NamedTuple):
    """The answer to an ``inject_fault`` request."""

    fault: Optional[ActuatorFault]      # None: refused, nothing changed
    reason: str                         # the reason every result of the response carries
    log: str                            # the node's line (a warning when refused)


def answer_inject(fields: Sequence[Tuple[str, Any]], force_limit: float, now: float,
                  limit_mode: str, duration: Optional[float]) -> FaultAnswer:
    """Validate every field of an ``inject_fault`` request at once: the fault, or why not.

    Parameters
    ----------
    fields : sequence of (str, value)
        The request's parameters in order, a value None where it is not set.
    force_limit : float
        The bound of a stuck force (N); 0 = none.
    now : float
        Plant time (s): ``after`` counts from it, ``at`` may not lie before it.
    limit_mode : {'symmetric', 'one_sided'}
        The plant's reading of the input limit (13).
    duration : float or None
        The run's plant time (s): ``at`` may not lie beyond it.

    """
    names = [name for name, _ in fields]
    spec: Dict[str, Any] = {}
    try:
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise FaultSpecError(dup[0], 'given more than once')
        for name, value in fields:
            if value is not None or name not in FAULT_FIELDS:
                spec[name] = value
        fault = parse_fault(spec, force_limit, now=now, limit_mode=limit_mode,
                            duration=duration)
    except FaultSpecError as exc:
        # Every result carries the reason: the field at fault may be one not given.
        reason = f'refused, nothing changed: {exc}'
        return FaultAnswer(None, reason, f'inject_fault {spec}: {reason}')
    text = f'scheduled {fault.describe()} (plant time now {now:.3f} s)'
    return FaultAnswer(fault, text, text)

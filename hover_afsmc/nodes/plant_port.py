"""What the plant's timing drivers may use of the plant, and what the plant needs of ROS.

:class:`PlantPort` is the whole surface the drivers see; the plant's run
(:class:`~hover_afsmc.nodes.plant_run.PlantRun`) implements it, and a unit test can
implement it without DDS.  The state, the step and the stamps are the core's
:class:`~hover_afsmc.core.stepper.LoopStepper`, reached as ``port.loop``.
:class:`PlantIO` is what the run needs of the node: ROS time, timers, the graph,
``fault_status``, the exit.
"""

from typing import Any, Callable, List, Optional, Protocol, Tuple

from hover_afsmc.core.stepper import LoopStepper


class PlantPort(Protocol):
    """The plant as its timing drivers see it (the node's PlantRun, a fake in a test)."""

    #: The plant side of the loop: ``loop.k`` is the current step, ``loop.clock`` the stamps.
    loop: LoopStepper

    @property
    def log(self) -> Any:
        """The node's logger (``info``, ``warning``, ``error``)."""

    @property
    def running(self) -> bool:
        """Tell whether the loop is stepping (started, not finished)."""

    def now_ns(self) -> int:
        """Return the ROS time now (ns), the clock of the stamps in realtime."""

    def setting(self, name: str) -> Any:
        """Return the current value of one of the plant's parameters."""

    def timer(self, period: float, callback: Callable[[], None]) -> Any:
        """Create a timer of ``period`` s; :meth:`cancel_timer` ends it."""

    def cancel_timer(self, timer: Any) -> None:
        """End a timer made by :meth:`timer`."""

    def step(self, command: Any) -> bool:
        """Apply the command of step k and move on; True if the loop goes on."""

    def publish_state(self) -> None:
        """Publish the state of step k (and the forces applied over the step before)."""

    def slowest_recorder(self) -> Optional[Tuple[str, int]]:
        """Return (node name, steps behind) of the slowest recorder that reported, or None."""

    def command_sources(self) -> List[str]:
        """Return the names of the nodes that publish rotor_command."""

    def endpoints(self) -> frozenset:
        """Return the GIDs of the loop's matched readers and writers (a restart is new)."""

    def set_watchdog(self, active: bool) -> None:
        """Note whether the watchdog applies the safe input (log and fault_status)."""

    def publish_stats(self, stats: dict) -> None:
        """Publish loop_stats with these figures."""


class PlantIO(Protocol):
    """The plant node as the plant's run sees it: the ROS side, no decision."""

    def now_ns(self) -> int:
        """Return the ROS time now (ns)."""

    def timer(self, period: float, callback: Callable[[], None]) -> Any:
        """Create a ROS timer of ``period`` s."""

    def cancel_timer(self, timer: Any) -> None:
        """End a timer made by :meth:`timer`."""

    def endpoints(self) -> frozenset:
        """Return the GIDs of the loop's matched readers and writers."""

    def command_sources(self) -> List[str]:
        """Return the names of the nodes that publish rotor_command."""

    def publish_stats(self, stats: dict) -> None:
        """Publish loop_stats with these figures."""

    def publish_status(self, **fields: Any) -> None:
        """Publish fault_status with these fields (``ros/diagnostics.fault_status``)."""

    def exit(self, diverged: bool, ack_timeout: float) -> None:
        """Wait for every reader's acknowledgment (``ack_timeout`` s a writer), then exit."""

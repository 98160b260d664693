"""When a recorder takes the loop's ``state``: once the publishers of its other topics match.

The plant steps once its ``state`` readers have been matched (its start gate counts them),
and from then on every topic moves.  A recorder that subscribes to ``state`` last, once
its other subscriptions have been matched by the publishers it knows of, has each of them
from the loop's first step, however late its discovery of one participant (the
controller, say) comes.  No ROS here: the recorder hands in what its subscriptions and
its graph count.
"""

from typing import List, Mapping, Optional

from hover_afsmc.core._types import Decision

#: Topics that a loop always has a publisher of, whatever its mode and rig: the
#: controller's command and the plant's forces and status.  The plant does not step
#: without either node, so waiting for them never holds a loop that could run.
ALWAYS_PUBLISHED = ('rotor_command', 'applied_thrust', 'fault_status')


class StateHold:
    """Whether a recorder subscribes to ``state`` yet (pure: the node gives the counts).

    A topic waits for as many matched publishers as the recorder's graph shows, and one
    of :data:`ALWAYS_PUBLISHED` for one at least.  After ``patience`` s the graph's count
    no longer holds it (a publisher whose QoS cannot match never will), the rule of
    :data:`ALWAYS_PUBLISHED` still does.

    Parameters
    ----------
    start : float
        Monotonic time (s) of the recorder's start.
    patience : float
        How long (s) publishers seen in the graph but not matched hold ``state``.

    """

    def __init__(self, start: float, patience: float = 5.0) -> None:
        self.start = start
        self.patience = patience
        self.taken = False
        self._logged: Optional[float] = None

    def unmatched(self, now: float, matched: Mapping[str, int],
                  seen: Mapping[str, int]) -> List[str]:
        """Return the topics still waited for, in words (``matched``/``seen``: per topic)."""
        out = []
        for topic in sorted(matched):
            need = seen.get(topic, 0) if now - self.start <= self.patience else 0
            if topic.rsplit('/', 1)[-1] in ALWAYS_PUBLISHED:
                need = max(need, 1)
            if matched[topic] < need:
                out.append(f'{topic} ({matched[topic]} of {need} publishers matched)')
        return out

    def poll(self, now: float, matched: Mapping[str, int], seen: Mapping[str, int]
             ) -> Decision:
        """Go once every topic's publishers are matched; else wait (a line every 5 s)."""
        if self.taken:
            return Decision(False)
        missing = self.unmatched(now, matched, seen)
        if not missing:
            self.taken = True
            return Decision(True)
        if now - self.start > 1.0 and (self._logged is None or now - self._logged > 5.0):
            self._logged = now
            return Decision(False, 'state waits until these are matched, so that the bag '
                            'has every topic from the first step: ' + ', '.join(missing))
        return Decision(False)

"""The live view's process in a planned graph (``run_experiment --live``, ``live:=true``)."""

from typing import Iterable

from hover_afsmc.graph.plan import NodeSpec

#: Where the live view listens unless told otherwise (this machine only).
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765


def live_spec(loops: Iterable[str], port: int = DEFAULT_PORT,
              host: str = DEFAULT_HOST) -> NodeSpec:
    """Return the ``live_view`` process that serves the loops of ``loops`` (controllers).

    It is a viewer, not part of a loop: normal scheduling, and no plant waits for it.
    """
    return NodeSpec('live_view', 'live_view', '/',
                    {'namespaces': [f'/{c}' for c in loops], 'port': int(port),
                     'host': host})

"""Command-line entry points that need no ROS runtime (and the runner, which starts it)."""

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message):
        """Print ``<prog>: error: <message>`` and exit 2, without the usage block."""
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)


def controllers_arg(text):
    """Argparse type of a controller option: one name, ``a,b,...`` or ``both``.

    Names come from the controller registry (built in, or a package's entry point); a bad
    one is the parser's one-line error.
    """
    from hover_afsmc.core.controllers import RegistryError  # cost: scipy, for the CLIs taking one
    from hover_afsmc.core.controllers.registry import parse_controllers  # cost: as above
    try:
        return parse_controllers(text)
    except RegistryError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def controller_arg(text):
    """Argparse type of an option that takes exactly one controller name."""
    names = controllers_arg(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f'one controller, got {text!r}')
    return names[0]

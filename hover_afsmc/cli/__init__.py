"""Command-line entry points that need no ROS runtime (and the runner, which starts it)."""

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message):
        """Print ``<prog>: error: <message>`` and exit 2, without the usage block."""
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)

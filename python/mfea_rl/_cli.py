"""The `mfea-rl` command of a venv: the crate's own command line, run in this process."""

import sys

from . import _native


def main() -> None:
    sys.exit(_native.cli_main(sys.argv))

"""The ``csd`` command installed with the package: the Rust binary's command line, run by
the library inside this interpreter (same subcommands, output and exit status)."""
import os
import signal
import sys


def main() -> None:
    from . import _csd

    # Ctrl-C ends the command at once, as it ends the binary (Python's handler would wait
    # for the library to return).
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    program = os.path.abspath(sys.argv[0])  # this script: what `csd slurm` writes into jobs
    sys.exit(_csd.cli(sys.argv, program))

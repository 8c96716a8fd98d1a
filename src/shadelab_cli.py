"""The ``shadelab`` console script, outside the package so that Ctrl-C is handled from its first
instruction: importing ``shadelab`` (Numba) takes about a second, and an interrupt there must also end
with one line and exit code 130, not a traceback."""

import signal
import sys

_received = False


def _on_sigint(signum, frame):
    global _received
    _received = True
    raise KeyboardInterrupt


def main() -> int:
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        from shadelab.cli import main as shadelab_main
    except KeyboardInterrupt:
        print("shadelab: interrupted", file=sys.stderr)
        return 130
    try:
        return shadelab_main(interrupted=_received)
    except KeyboardInterrupt:
        print("shadelab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

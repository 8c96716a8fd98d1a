"""The ``shadelab`` command: ``render``, ``compare``, ``brdf``, ``warmup``, ``lab`` and ``sweep``.

Bad input (a :class:`~shadelab.errors.ShadelabError`, a missing file, an unwritable output) prints one
line ``shadelab: error: ...`` to stderr and exits with code 2, without a traceback. Ctrl-C at any
moment prints ``shadelab: interrupted`` and exits with code 130 without writing an output (see
:mod:`shadelab.interrupts`).
"""

from __future__ import annotations

import argparse
import sys

from . import interrupts
from .errors import ShadelabError


def build_parser() -> argparse.ArgumentParser:
    from . import commands, warmup
    from .analysis import command as brdf_command
    from .lab import command as lab_command
    from .sweep import command as sweep_command

    parser = argparse.ArgumentParser(prog="shadelab", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_render_parser(sub)
    commands.add_compare_parser(sub)
    brdf_command.add_parser(sub)
    warmup.add_parser(sub)
    lab_command.add_parser(sub)
    sweep_command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None, interrupted: bool = False) -> int:
    """Run the command in ``argv``; returns the exit code. ``interrupted``: Ctrl-C arrived before this
    call (see ``shadelab_cli``)."""
    previous = interrupts.install(interrupted)
    try:
        interrupts.check()
        parser = build_parser()
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except (ShadelabError, FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as e:
        if interrupts.received():  # an error that follows a swallowed Ctrl-C is the interrupt's doing
            print("shadelab: interrupted", file=sys.stderr)
            return 130
        msg = str(e) if isinstance(e, ShadelabError) else f"{e.strerror}: {e.filename}"
        print(f"shadelab: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        detail = f": {e}" if isinstance(e, interrupts.Interrupted) and str(e) else ""
        print(f"shadelab: interrupted{detail}", file=sys.stderr)
        return 130
    finally:
        interrupts.restore(previous)


if __name__ == "__main__":
    sys.exit(main())

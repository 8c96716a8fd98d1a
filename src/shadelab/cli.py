"""The ``shadelab`` command: ``render``, ``compare``, ``brdf``, ``warmup`` and ``sweep``.

Bad input (a :class:`~shadelab.errors.ShadelabError`, a missing file, an unwritable output) prints one
line ``shadelab: error: ...`` to stderr and exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys

from .errors import ShadelabError


def build_parser() -> argparse.ArgumentParser:
    from . import commands, warmup
    from .analysis import command as brdf_command
    from .sweep import command as sweep_command

    parser = argparse.ArgumentParser(prog="shadelab", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_render_parser(sub)
    commands.add_compare_parser(sub)
    brdf_command.add_parser(sub)
    warmup.add_parser(sub)
    sweep_command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ShadelabError, FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as e:
        msg = str(e) if isinstance(e, ShadelabError) else f"{e.strerror}: {e.filename}"
        print(f"shadelab: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shadelab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The ``shadelab lab`` subcommand: start the lab's server and print its address."""

from __future__ import annotations

import os
import sys

from ..errors import ShadelabError

DEFAULT_SCENE = os.path.join("examples", "scenes", "bunny", "scene.toml")


def default_scene() -> str:
    """The shipped bunny scene: beside the package in a source checkout, else the current folder's."""
    here = os.path.dirname(os.path.abspath(__file__))
    for root in (os.path.join(here, "..", "..", ".."), os.getcwd()):
        path = os.path.normpath(os.path.join(root, DEFAULT_SCENE))
        if os.path.isfile(path):
            return path
    raise ShadelabError(f"no scene given and the shipped example {DEFAULT_SCENE!r} was not found")


def add_parser(sub) -> None:
    """Register ``shadelab lab``."""
    p = sub.add_parser(
        "lab",
        help="the lighting lab in the browser",
        description="Start the lighting lab: a page with the rendered view, a control per BRDF parameter "
        "and the BRDF's analysis beside it. Binds 127.0.0.1 on a free port and prints the address.",
    )
    p.add_argument("scene", nargs="?", help="a .toml scene or a mesh file (default: the shipped bunny)")
    p.add_argument("--port", type=int, default=0, help="port to listen on (default: a free one)")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; others reach it only if set)"
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--width", type=int, help="image width in pixels (default: the scene's)")
    p.add_argument("--height", type=int, help="image height in pixels (default: the scene's)")
    p.set_defaults(func=run_lab)


def run_lab(args) -> int:
    """Run the lab until interrupted; returns the exit code."""
    from . import INSTALL_HINT, missing_packages

    if missing_packages():
        raise ShadelabError(INSTALL_HINT)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"shadelab lab: warning: listening on {args.host}: anyone who can reach this address can use "
            "the lab (and the CPU it renders on)",
            file=sys.stderr,
            flush=True,
        )
    if not 0 <= args.port <= 65535:
        raise ShadelabError(f"--port {args.port}: expected 0 (a free port) to 65535")
    for name in ("width", "height"):
        value = getattr(args, name)
        if value is not None and not 8 <= value <= 4096:
            raise ShadelabError(f"--{name} {value}: expected 8 to 4096 pixels")
    from .. import load_scene
    from ..api import with_overrides

    path = args.scene or default_scene()
    scene = with_overrides(load_scene(path), width=args.width, height=args.height)
    from trame.app import get_server

    from ..compilation import prefer_ready_kernels
    from .app import build

    server = get_server("shadelab-lab", client_type="vue3")
    prefer_ready_kernels(True)  # a first use compiles in the background; the view stays live
    build(scene, server)

    @server.controller.add("on_server_ready")
    def _announce(**_):
        host = f"[{args.host}]" if ":" in args.host else args.host
        print(f"shadelab lab: {path} at http://{host}:{server.port}/", flush=True)

    argv, sys.argv = sys.argv, sys.argv[:1]  # trame reads sys.argv; the options above are ours
    try:
        server.start(
            port=args.port,
            host=args.host,
            open_browser=not args.no_browser,
            show_connection_info=False,
            disable_logging=True,
            timeout=0,
        )
    finally:
        sys.argv = argv
    return 0

"""The ``shadelab sweep`` subcommand: ``shadelab sweep SWEEP.toml -o DIR [--workers N | --scheduler
tcp://HOST:PORT] [--resume]``."""

from __future__ import annotations

import time


def add_parser(sub) -> None:
    """Register ``shadelab sweep``."""
    p = sub.add_parser(
        "sweep",
        help="render every combination of a sweep file's axes, with a manifest and a contact sheet",
        description="Render every combination of the axes of a sweep file (a scene and lists of values "
        "for its keys) into DIR/images, with DIR/manifest.json and the contact sheet DIR/sheet.png.",
    )
    p.add_argument("sweep", help="the sweep file (.toml)")
    p.add_argument("-o", "--output", required=True, help="output folder DIR")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="render in N local worker processes")
    where.add_argument("--scheduler", help="render on the Dask cluster of this scheduler (tcp://HOST:PORT)")
    p.add_argument(
        "--resume", action="store_true", help="keep the images already in DIR and render only the missing"
    )
    p.set_defaults(func=run_sweep)


def run_sweep(args) -> int:
    """Run the sweep; exit code 0 when every image is done, 1 when some failed."""
    from .run import sweep

    start = time.perf_counter()
    manifest = sweep(
        args.sweep,
        args.output,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        progress=True,
    )
    images = manifest["images"]
    done = sum(e["status"] == "done" for e in images)
    print(f"swept {done} of {len(images)} images in {time.perf_counter() - start:.2f} s -> {args.output}")
    failed = [e for e in images if e["status"] == "failed"]
    for entry in failed[:5]:
        print(f"image {entry['index']} failed: {entry.get('error', '')}")
    return 1 if failed else 0

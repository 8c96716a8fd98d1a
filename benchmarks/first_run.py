"""First contact: the README's render of the shipped Cornell box with an empty kernel cache, again with
the cache it left, from a second copy of the sources at another path, and `shadelab warmup` on an empty
cache (its jobs in parallel processes).

Every figure is the wall-clock time of a whole `shadelab` process (import, scene, compilation, render,
PNG), each in a fresh cache folder of its own unless stated. Run from the repository root with the
project's venv: `.venv/bin/python benchmarks/first_run.py [--skip-cold]`.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "examples" / "scenes" / "cornell-box" / "scene.toml"


def timed(command: list[str], cache: Path, cwd: Path = ROOT, pythonpath: Path | None = None) -> float:
    env = {**os.environ, "SHADELAB_CACHE_DIR": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    started = time.perf_counter()
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        sys.exit(f"{' '.join(command)} failed:\n{result.stderr[-2000:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--skip-cold", action="store_true", help="skip the empty-cache figures; use the user's cache"
    )
    args = parser.parse_args()
    python = sys.executable
    render = [python, "-m", "shadelab", "render", str(SCENE), "-o"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"
        rows = []
        if not args.skip_cold:
            rows.append(("render, empty cache", timed([*render, str(tmp / "a.png")], cache)))
        else:  # the user's own cache, as `shadelab warmup` left it
            from shadelab.kernel_cache import cache_root

            cache = cache_root()
        rows.append(("render again, the cache it left", timed([*render, str(tmp / "b.png")], cache)))
        clone = tmp / "clone" / "src"
        shutil.copytree(
            ROOT / "src" / "shadelab", clone / "shadelab", ignore=shutil.ignore_patterns("__pycache__")
        )
        rows.append(
            (
                "render from a second copy of the sources, same cache",
                timed([*render, str(tmp / "c.png")], cache, cwd=tmp, pythonpath=clone),
            )
        )
        if not args.skip_cold:
            warm = tmp / "warmup-cache"
            rows.append(("shadelab warmup, empty cache", timed([python, "-m", "shadelab", "warmup"], warm)))
            rows.append(("render after warmup", timed([*render, str(tmp / "d.png")], warm)))
    print(f"{'what':<56} {'seconds':>8}")
    for name, seconds in rows:
        print(f"{name:<56} {seconds:8.1f}")


if __name__ == "__main__":
    main()

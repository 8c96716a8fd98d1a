"""DIR/manifest.json: every image of a sweep, its parameters, seed, files, render time and status.

::

    {"sweep": "...", "scene": "...", "shadelab": "0.1.0", "axes": [...], "set": {...},
     "images": [{"index": 0, "params": {...}, "file": "images/KEY.png", "linear": "images/KEY.exr",
                 "status": "done", "seed": 0, "key": "KEY", "render_seconds": 0.21,
                 "task_seconds": 0.23, "overhead_cpu_seconds": 0.02, "worker": "host:pid"}, ...],
     "sheet": "sheet.png"}

``file`` and ``linear`` are relative to DIR; ``status`` is "done", "pending" (not rendered yet) or
"failed" (with ``error``). The file is rewritten atomically, so a reader always sees a whole one.
"""

from __future__ import annotations

import json
import os

from .. import __version__
from ..atomic import write_atomically
from .jobs import Job
from .spec import SweepSpec

MANIFEST = "manifest.json"
DONE, PENDING, FAILED = "done", "pending", "failed"
_ENCODER = json.JSONEncoder()


def job_entry(job: Job, status: str = PENDING) -> dict:
    """The manifest entry of a job not rendered yet (or, with ``status``, in another state)."""
    png, linear = job.files
    return {
        "index": job.index,
        "params": dict(job.params),
        "file": png,
        "linear": linear,
        "status": status,
        "seed": job.seed,
        "key": job.key,
    }


def new_manifest(spec: SweepSpec, jobs: list[Job]) -> dict:
    """A manifest with every job pending."""
    return {
        "sweep": os.path.abspath(spec.path),
        "scene": spec.scene_path,
        "shadelab": __version__,
        "axes": [{"keys": list(a.keys), "values": [list(v) for v in a.values]} for a in spec.axes],
        "set": dict(spec.fixed),
        "images": [job_entry(job) for job in jobs],
        "sheet": None,
    }


def read_manifest(folder: str) -> dict | None:
    """DIR/manifest.json, or None when there is none or it cannot be read."""
    try:
        with open(os.path.join(folder, MANIFEST), encoding="utf-8") as f:
            manifest = json.load(f)
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) and isinstance(manifest.get("images"), list) else None


def manifest_text(manifest: dict) -> str:
    """The manifest as JSON text: a line for each top-level key and for each image (json's C encoder
    writes each line; an indented dump runs in Python and costs about six times as much)."""
    encode = _ENCODER.encode
    lines = []
    for key, value in manifest.items():
        if key == "images" and value:
            lines.append(f"{encode(key)}: [\n  " + ",\n  ".join(map(encode, value)) + "\n ]")
        else:
            lines.append(f"{encode(key)}: {encode(value)}")
    return "{\n " + ",\n ".join(lines) + "\n}"


def write_manifest(folder: str, manifest: dict) -> None:
    """Write DIR/manifest.json atomically."""
    text = manifest_text(manifest)

    def write(temp: str) -> None:
        with open(temp, "w", encoding="utf-8") as f:
            f.write(text + "\n")

    write_atomically(os.path.join(folder, MANIFEST), write)

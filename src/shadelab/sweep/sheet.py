"""The contact sheet of a sweep: its images in one labelled grid (shadelab.image.labelled_grid).

Columns are the steps of the last axis; rows the combinations of the other axes (one row for a
sweep of one axis). A cell whose image is not done stays empty.
"""

from __future__ import annotations

import itertools
import os

import numpy as np

from .jobs import Job
from .spec import SweepSpec

SHEET = "sheet.png"


def sheet_layout(spec: SweepSpec) -> tuple[list[tuple[int, ...]], list[str], list[str]]:
    """The rows (steps of every axis but the last), their labels, and the column labels."""
    if not spec.axes:
        return [()], [""], ["the scene"]
    *row_axes, col_axis = spec.axes
    rows = list(itertools.product(*(range(len(a.values)) for a in row_axes)))
    row_labels = [", ".join(a.label(s) for a, s in zip(row_axes, steps, strict=True)) for steps in rows]
    col_labels = [col_axis.label(s) for s in range(len(col_axis.values))]
    return rows, row_labels, col_labels


def _png_pixels(path: str) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.uint8)


def write_sheet(folder: str, spec: SweepSpec, jobs: list[Job], done: set[int]) -> str:
    """Compose the done images (their PNGs, already tone mapped and sRGB-encoded, read back) into
    DIR/sheet.png, written atomically; returns the sheet's path relative to DIR."""
    from PIL import Image

    from ..atomic import write_atomically
    from ..image import labelled_grid

    rows, row_labels, col_labels = sheet_layout(spec)
    by_steps = {job.steps: job for job in jobs}
    cells = []
    for row in rows:
        cells.append([])
        for col in range(len(col_labels)):
            job = by_steps[row + (col,)] if spec.axes else jobs[0]
            image = _png_pixels(os.path.join(folder, job.files[0])) if job.index in done else None
            cells[-1].append(image)
    if all(c is None for r in cells for c in r):
        cells[0][0] = np.zeros((1, 1, 3), np.uint8)
    labels = row_labels if any(row_labels) else None
    sheet = Image.fromarray(labelled_grid(cells, row_labels=labels, col_labels=col_labels), "RGB")
    # zlib level 1: the sheet is large and rewritten per sweep; a third of level 6's time, ~10% larger
    write_atomically(
        os.path.join(folder, SHEET), lambda temp: sheet.save(temp, format="PNG", compress_level=1)
    )
    return SHEET

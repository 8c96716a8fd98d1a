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


def write_sheet(folder: str, spec: SweepSpec, jobs: list[Job], done: set[int], tonemap: str) -> str:
    """Compose the done images (read back from their linear files) into DIR/sheet.png, atomically;
    returns the sheet's path relative to DIR."""
    from ..image import labelled_grid, load_image, save_image
    from ..image.srgb import srgb_decode

    rows, row_labels, col_labels = sheet_layout(spec)
    by_steps = {job.steps: job for job in jobs}
    cells = []
    for row in rows:
        cells.append([])
        for col in range(len(col_labels)):
            job = by_steps[row + (col,)] if spec.axes else jobs[0]
            image = load_image(os.path.join(folder, job.files[1])) if job.index in done else None
            cells[-1].append(image)
    if all(c is None for r in cells for c in r):
        cells[0][0] = np.zeros((1, 1, 3), np.float32)
    labels = row_labels if any(row_labels) else None
    grid = labelled_grid(cells, row_labels=labels, col_labels=col_labels, tonemap=tonemap)
    save_image(os.path.join(folder, SHEET), srgb_decode(grid / 255.0))
    return SHEET

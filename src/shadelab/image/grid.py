"""A labelled grid of images (rows x columns) for side-by-side comparisons (``shadelab compare``)."""

from __future__ import annotations

import numpy as np

from ..errors import ShadelabError
from .io import to_display8

BACKGROUND = (255, 255, 255)
TEXT = (0, 0, 0)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one fixed bitmap size
        return ImageFont.load_default()


def _as_uint8(image, tonemap: str, exposure: float) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3):
        raise ShadelabError(f"labelled_grid: image of shape {a.shape}: expected (H, W, 3) or (H, W)")
    a = np.broadcast_to(a, a.shape[:2] + (3,))
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    return to_display8(a, tonemap, exposure)


def labelled_grid(
    images: list[list[np.ndarray]],
    row_labels: list[str] | None = None,
    col_labels: list[str] | None = None,
    tonemap: str = "clamp",
    exposure: float = 1.0,
    font_size: int = 16,
    gap: int = 4,
) -> np.ndarray:
    """Compose images into one uint8 RGB picture (H, W, 3), row 0 = top.

    images : rows of cells; each cell is linear float (H, W, 3) radiance (tone mapped and sRGB-encoded
        here) or an already display-ready uint8 (H, W, 3); None leaves a cell empty. Cells may differ in
        size: each is centred in a cell as large as the largest image.
    row_labels : one label per row, drawn left of it; col_labels : one per column, drawn above it.
    """
    from PIL import Image, ImageDraw

    rows = [[None if c is None else _as_uint8(c, tonemap, exposure) for c in row] for row in images]
    n_rows = len(rows)
    n_cols = max((len(r) for r in rows), default=0)
    if n_rows == 0 or n_cols == 0:
        raise ShadelabError("labelled_grid: no images given")
    if row_labels is not None and len(row_labels) != n_rows:
        raise ShadelabError(f"labelled_grid: {len(row_labels)} row labels for {n_rows} rows")
    if col_labels is not None and len(col_labels) != n_cols:
        raise ShadelabError(f"labelled_grid: {len(col_labels)} column labels for {n_cols} columns")
    cells = [c for r in rows for c in r if c is not None]
    cell_h = max(c.shape[0] for c in cells)
    cell_w = max(c.shape[1] for c in cells)

    font = _font(font_size)
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))

    def text_size(text: str) -> tuple[int, int]:
        left, top, right, bottom = measure.textbbox((0, 0), text, font=font)
        return right - left, bottom - top

    label_w = max((text_size(t)[0] for t in row_labels), default=0) + 2 * gap if row_labels else 0
    label_h = max((text_size(t)[1] for t in col_labels), default=0) + 2 * gap if col_labels else 0
    width = label_w + n_cols * cell_w + (n_cols + 1) * gap
    height = label_h + n_rows * cell_h + (n_rows + 1) * gap
    canvas = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(canvas)

    def cell_origin(i: int, j: int) -> tuple[int, int]:
        return label_w + gap + j * (cell_w + gap), label_h + gap + i * (cell_h + gap)

    for i, row in enumerate(rows):
        for j, cell in enumerate(row):
            if cell is None:
                continue
            x, y = cell_origin(i, j)
            h, w = cell.shape[:2]
            canvas.paste(Image.fromarray(cell, "RGB"), (x + (cell_w - w) // 2, y + (cell_h - h) // 2))
    for j, text in enumerate(col_labels or []):
        x, _ = cell_origin(0, j)
        tw, _ = text_size(text)
        draw.text((x + (cell_w - tw) // 2, gap), text, fill=TEXT, font=font)
    for i, text in enumerate(row_labels or []):
        _, y = cell_origin(i, 0)
        _, th = text_size(text)
        draw.text((gap, y + (cell_h - th) // 2), text, fill=TEXT, font=font)
    return np.asarray(canvas, dtype=np.uint8).copy()

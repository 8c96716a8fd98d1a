"""Reading a binary triangle PLY through plyfile, without importing trimesh.

trimesh's import costs about half a second (it brings in SciPy's spatial and optimize modules and
networkx); plyfile maps a binary PLY's elements as NumPy records in milliseconds. This module reads
the PLYs that trimesh would read into exactly the same arrays with nothing to reinterpret: binary,
one ``vertex`` element (x, y, z; nx, ny, nz when given; any other property that is not a texture
coordinate) and one ``face`` element whose vertex index list (``vertex_indices`` or
``vertex_index``) has three valid indices in every face. Every other PLY (ASCII, texture
coordinates, polygons, other elements, indices out of range, anything plyfile cannot parse) is left
to trimesh: :func:`read_triangle_ply` returns None for it. Tests compare both readers array by
array: positions and faces are equal, the unit normals to 4e-16 (trimesh divides them by their
length twice).
"""

from __future__ import annotations

import numpy as np

INDEX_NAMES = ("vertex_indices", "vertex_index")  # the face list names trimesh accepts
HEADER_BYTES = 1 << 16  # where the header must end
TEXCOORD_NAMES = {"texture_u", "texture_v", "u", "v", "s", "t", "texcoord"}  # read by trimesh as UVs


def read_triangle_ply(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """The binary triangle PLY at ``path`` as (positions (V, 3) float64, faces (F, 3) int64, the
    file's vertex normals (V, 3) float64 as written, or None), in the file's frame and units; None
    where the file is not one this reader takes (see the module docstring): trimesh reads it."""
    import plyfile

    try:
        with open(path, "rb") as stream:
            header = stream.read(HEADER_BYTES).split(b"end_header", 1)[0].lower()
            # plyfile reads text and unmapped lists value by value: those files are trimesh's
            if b"format binary" not in header or header.count(b"property list") != 1:
                return None
            stream.seek(0)
            data = plyfile.PlyData.read(
                stream, mmap="c", known_list_len={"face": dict.fromkeys(INDEX_NAMES, 3)}
            )
        if [e.name for e in data.elements] != ["vertex", "face"]:
            return None
        vertex, face = data["vertex"], data["face"]
        (index_name,) = [p.name for p in face.properties if isinstance(p, plyfile.PlyListProperty)]
        names = {p.name for p in vertex.properties} | {p.name for p in face.properties}
        if index_name not in INDEX_NAMES or names & TEXCOORD_NAMES or not {"x", "y", "z"} <= names:
            return None
        positions = np.column_stack([vertex.data[c].astype(np.float64) for c in "xyz"])
        normals = None
        if {"nx", "ny", "nz"} <= names:
            normals = np.column_stack([vertex.data[c].astype(np.float64) for c in ("nx", "ny", "nz")])
        faces = np.ascontiguousarray(face.data[index_name], dtype=np.int64)
    except (plyfile.PlyParseError, ValueError, OSError, IndexError, KeyError, TypeError):
        return None  # trimesh reads it, or says what is wrong with it
    if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(positions):
        return None
    return positions, faces, normals

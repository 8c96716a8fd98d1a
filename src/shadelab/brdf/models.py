"""BRDF objects: parameters + the vectorised ``eval``, ``sample`` and ``pdf`` of the compiled kernels."""

from __future__ import annotations

import numpy as np

from . import batch
from . import record as R
from .jit import quiet_first_call


class BRDF:
    """A reflectance model.

    Attributes
    ----------
    name : the model's ``brdf`` name ("lambert", "phong", ...)
    params : dict of the parameters it was built from (the scene-file keys)
    record : (RECORD_SIZE,) float64, the packed parameters read by :mod:`shadelab.brdf.kernels`
    blob : (B,) float64 large tables (measured data), usually empty
    is_delta : True when the whole BRDF is a delta lobe (eval is 0; only ``sample`` reflects light)
    """

    def __init__(self, name: str, params: dict, record: np.ndarray, blob: np.ndarray | None = None):
        self.name = name
        self.params = dict(params)
        self.record = record
        self.blob = np.zeros(0) if blob is None else np.ascontiguousarray(blob, dtype=np.float64)
        self.is_delta = bool(record[R.IS_DELTA])

    def _blob(self) -> np.ndarray:
        return self.blob if self.blob.size else np.zeros(1)

    def eval(self, wi, wo) -> np.ndarray:
        """f_r(wi, wo) without the cosine. wi, wo: (..., 3) unit vectors, local frame (normal +z),
        both pointing away from the surface. Returns (..., 3) RGB in 1/sr; 0 below the horizon."""
        a, lead = batch.as_dirs(wi)
        b, lead_b = batch.as_dirs(wo)
        a, b = np.broadcast_arrays(a, b)
        out = np.empty((a.shape[0], 3))
        with quiet_first_call(batch.eval_batch):
            batch.eval_batch(self.record, self._blob(), np.ascontiguousarray(a), np.ascontiguousarray(b), out)
        return out.reshape(np.broadcast_shapes(lead, lead_b) + (3,))

    def sample(self, wo, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample incident directions. wo: (..., 3) local frame; u: (..., 2) uniform in [0, 1).

        Returns wi (..., 3), weight = f cos(theta_i) / pdf (..., 3), pdf (...) in 1/sr (1 for a
        delta lobe, 0 where no direction was produced)."""
        w, lead = batch.as_dirs(wo)
        u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, float), lead + (2,)).reshape(-1, 2))
        n = w.shape[0]
        wi, weight, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        batch.sample_batch(self.record, self._blob(), w, u, wi, weight, pdf)
        return wi.reshape(lead + (3,)), weight.reshape(lead + (3,)), pdf.reshape(lead)

    def pdf(self, wo, wi) -> np.ndarray:
        """Solid-angle density (1/sr) with which ``sample(wo, .)`` returns wi; (...)."""
        a, lead = batch.as_dirs(wo)
        b, lead_b = batch.as_dirs(wi)
        a, b = np.broadcast_arrays(a, b)
        out = np.empty(a.shape[0])
        batch.pdf_batch(self.record, self._blob(), np.ascontiguousarray(a), np.ascontiguousarray(b), out)
        return out.reshape(np.broadcast_shapes(lead, lead_b))

    def __repr__(self) -> str:
        return f"BRDF({self.name!r}, {self.params!r})"

"""BRDF objects: parameters + the vectorised ``eval``, ``sample`` and ``pdf`` of the compiled kernels."""

from __future__ import annotations

import numpy as np

from .. import validate
from . import batch
from . import record as R


def _precision(*arrays) -> type:
    """np.float32 when every argument is a float32 array, else np.float64."""
    return np.float32 if all(getattr(a, "dtype", None) == np.float32 for a in arrays) else np.float64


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
        self._single: tuple[np.ndarray, np.ndarray] | None = None
        self._kernels: dict = {}

    def _blob(self) -> np.ndarray:
        return self.blob if self.blob.size else np.zeros(1)

    def eval(self, wi, wo) -> np.ndarray:
        """f_r(wi, wo) without the cosine. wi, wo: (..., 3) directions, local frame (normal +z),
        both pointing away from the surface; non-unit ones are normalised, zero-length, non-finite and
        non-real ones refused (ShadelabError naming wi or wo). Returns (..., 3) RGB in 1/sr; 0 below the
        horizon. float32 when both wi and wo are float32 arrays (the kernels then run in float32),
        else float64."""
        precision = _precision(wi, wo)
        a, lead = batch.as_dirs(validate.directions(wi, "wi", precision), precision)
        b, lead_b = batch.as_dirs(validate.directions(wo, "wo", precision), precision)
        a, b = np.broadcast_arrays(a, b)
        out = np.empty((a.shape[0], 3), precision)
        rec, blob = self._record_in(precision)
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        self._kernel(batch.eval_batch, precision, len(a))(rec, blob, a, b, out)
        return out.reshape(np.broadcast_shapes(lead, lead_b) + (3,))

    def eval_soa(self, wi, wo, out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`eval` on structure-of-arrays, the layout of Mitsuba and Dr.Jit: wi, wo (3, N) (rows x, y,
        z), local frame, normalised or refused as in :meth:`eval`; returns (3, N) RGB rows (written into
        ``out`` when given). float32 when both are float32, else float64."""
        precision = _precision(wi, wo)
        a = validate.real_array(wi, "wi", precision)
        b = validate.real_array(wo, "wo", precision)
        if a.ndim != 2 or a.shape[0] != 3 or a.shape != b.shape:
            raise ValueError(f"wi and wo must both have shape (3, N), got {a.shape} and {b.shape}")
        if out is None:
            out = np.empty(a.shape, precision)
        elif out.shape != a.shape or out.dtype != precision or not out.flags.c_contiguous:
            raise ValueError(
                f"out must be a C-contiguous {np.dtype(precision).name} array of shape {a.shape}"
            )
        a = np.ascontiguousarray(validate.directions(a.T, "wi", precision).T)
        b = np.ascontiguousarray(validate.directions(b.T, "wo", precision).T)
        rec, blob = self._record_in(precision)
        self._kernel(batch.eval_batch_soa, precision, a.shape[1])(rec, blob, a, b, out)
        return out

    def _kernel(self, kernel, precision, pairs: int):
        """batch.rows_kernel for this record and a batch of ``pairs`` pairs, looked up once per kind."""
        key = (kernel, precision, pairs >= batch.FIXED_MIN_PAIRS)
        if key not in self._kernels:
            self._kernels[key] = batch.rows_kernel(kernel, self.record, precision, pairs)
        return self._kernels[key]

    def _record_in(self, precision) -> tuple[np.ndarray, np.ndarray]:
        """(record, blob) in ``precision``, the float32 copies made once."""
        if precision is np.float64:
            return self.record, self._blob()
        if self._single is None:
            self._single = self.record.astype(np.float32), self._blob().astype(np.float32)
        return self._single

    def sample(self, wo, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample incident directions. wo: (..., 3) local frame, normalised or refused as in
        :meth:`eval`; u: (..., 2) uniform numbers in [0, 1] (1 is taken as the largest float below it;
        others are refused).

        Returns wi (..., 3) unit, weight = f cos(theta_i) / pdf (..., 3), pdf (...) in 1/sr (1 for a
        delta lobe, 0 where no direction was produced)."""
        w, lead = batch.as_dirs(validate.directions(wo, "wo"))
        u = validate.uniforms(u, "u")
        u = np.ascontiguousarray(np.broadcast_to(u, lead + (2,)).reshape(-1, 2))
        n = w.shape[0]
        wi, weight, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        batch.sample_batch(self.record, self._blob(), w, u, wi, weight, pdf)
        return wi.reshape(lead + (3,)), weight.reshape(lead + (3,)), pdf.reshape(lead)

    def pdf(self, wo, wi) -> np.ndarray:
        """Solid-angle density (1/sr) with which ``sample(wo, .)`` returns wi; (...). wo, wi are
        normalised or refused as in :meth:`eval`."""
        a, lead = batch.as_dirs(validate.directions(wo, "wo"))
        b, lead_b = batch.as_dirs(validate.directions(wi, "wi"))
        a, b = np.broadcast_arrays(a, b)
        out = np.empty(a.shape[0])
        batch.pdf_batch(self.record, self._blob(), np.ascontiguousarray(a), np.ascontiguousarray(b), out)
        return out.reshape(np.broadcast_shapes(lead, lead_b))

    def __repr__(self) -> str:
        return f"BRDF({self.name!r}, {self.params!r})"

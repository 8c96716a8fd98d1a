"""PLACEHOLDER from_spec (lambert only); the full version follows."""
import numpy as np
from . import record as R
from .models import BRDF

def from_spec(spec):
    rec = R.new_record(R.LAMBERT)
    rec[R.COLOR_A:R.COLOR_A+3] = np.broadcast_to(np.asarray(spec.get("albedo", 0.5), float), 3)
    return BRDF("lambert", spec, rec)

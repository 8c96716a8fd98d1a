"""Sweeps: many renders of variants of one scene, and one big render split into tasks, on any
``concurrent.futures.Executor`` (this process, local worker processes, a Dask cluster).

The package is callable: ``shadelab.sweep(sweep_file, out_dir, ...)`` is :func:`shadelab.sweep.run.sweep`.
Modules: :mod:`.spec` (the sweep file), :mod:`.keys` (dotted scene keys), :mod:`.jobs` (images as jobs
and their content keys), :mod:`.task` (what a worker runs), :mod:`.executors` (where it runs),
:mod:`.manifest`, :mod:`.sheet` (the contact sheet), :mod:`.run` (``sweep``), :mod:`.split` (the split
render), :mod:`.command` (``shadelab sweep``).
"""

import sys
import types

from .run import sweep
from .split import render_split


class _CallableModule(types.ModuleType):
    def __call__(self, sweep_file, out_dir, **kw) -> dict:
        """:func:`shadelab.sweep.run.sweep`."""
        return sweep(sweep_file, out_dir, **kw)


sys.modules[__name__].__class__ = _CallableModule

__all__ = ["render_split", "sweep"]

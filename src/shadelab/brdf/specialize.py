"""Variants of a compiled kernel: the same bytecode compiled again, in single precision, with some of its
module constants fixed.

The BRDF math is written once, in float64 style: float literals such as ``0.5`` and module constants
such as ``INV_PI``. :func:`variant` compiles a kernel again from its own bytecode and, recursively,
every ``shadelab`` kernel it calls, with

- ``precision=np.float32``: every float literal, float module constant (``INV_PI``, ``math.pi``),
  tuple of floats and float64 table the code reads turned into float32, so that float32 inputs stay
  float32 (otherwise Numba promotes ``float32 * 0.5`` to float64). Magnitudes below float32's smallest
  normal number become that number and larger ones than its maximum become the maximum, so that a
  clamp such as ``max(x, 1e-300)`` still keeps a division finite;
- ``constants``: module globals of the given names fixed to the given integers (the model, the
  distribution, ...), which Numba and LLVM fold, so that the evaluation of one model in a loop has no
  branch left on the record and LLVM vectorises it. Such a global is declared with :func:`constant`
  (``FIXED_MODEL = specialize.constant("FIXED_MODEL")``): its value in the kernels compiled from the
  source is GENERIC, which makes them read the id from the record (the reference path). The variant
  replaces the globals a function's bytecode names, so a kernel reads a constant under its declared
  name (``from .batch import FIXED_MODEL``), never as a module attribute or under another name;
  :func:`variant` raises where that is broken, or where no kernel reads a constant it is given;
- ``math.sqrt`` as LLVM's square-root intrinsic in float32 (as Numba already does in float64);
- with constants, the kernels marked :func:`branches_on_ids` inlined into their callers, where the
  ids are constants, so that one branch is left of each and LLVM inlines the rest: the loop body is one
  piece of straight-line code that LLVM vectorises. In float64, a callee that reads none of the
  constants (itself or through its own callees) is called as it is.

A variant is cached on disk like any kernel, under its own name (the original's qualified name with the
precision and the constants), in the package's cache folder, whose name hashes every source file.
"""

from __future__ import annotations

import math
import types

import numba as nb
import numpy as np
from numba import types as nbtypes
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic

from .record import RECORD_SIZE

_variants: dict[tuple, CPUDispatcher] = {}
_branching: set[CPUDispatcher] = set()
_modules: dict[tuple, types.ModuleType] = {}
_constants: set[str] = set()

GENERIC = -1
"""The value of every :func:`constant` in the kernels compiled from the source: read the id at run time."""


def constant(name: str) -> int:
    """Declare the module global ``name`` (assign the result to it) as one that :func:`variant` may fix;
    returns GENERIC. Kernels branch on it (``if FIXED_MODEL == GENERIC: <generic code> else: <code for
    the fixed id>``); Numba folds the branch in each compiled version."""
    _constants.add(name)
    return GENERIC


@intrinsic
def record_tuple(typingctx, rec):
    """A contiguous 1-d record array (RECORD_SIZE values) as a tuple, one load per value. The model code
    reads its parameters from the tuple: no array (and no reference count) reaches the loop body.
    Numba's own to_fixed_tuple builds the tuple through a loop at every call; this is RECORD_SIZE loads."""
    if not (isinstance(rec, nbtypes.Array) and rec.ndim == 1 and rec.layout == "C"):
        return None
    result = nbtypes.UniTuple(rec.dtype, RECORD_SIZE)

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        value = context.get_constant_undef(result)
        for i in range(RECORD_SIZE):
            item = builder.load(builder.gep(array.data, [context.get_constant(nbtypes.intp, i)]))
            value = builder.insert_value(value, item, i)
        return value

    return result(rec), codegen


@intrinsic
def _sqrt(typingctx, x):
    """math.sqrt as LLVM's sqrt intrinsic. Numba calls libm's sqrtf for float32, which LLVM turns
    into the (vectorisable) intrinsic only where it can prove the argument non-negative."""
    if not isinstance(x, nbtypes.Float):
        return None

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.sqrt", [args[0].type])
        return builder.call(fn, args)

    return x(x), codegen


def branches_on_ids(kernel: CPUDispatcher) -> CPUDispatcher:
    """Mark a kernel that branches on ids passed as arguments (a distribution, a Fresnel term, ...): its
    variants with fixed constants are inlined into their callers, where the ids are constants and the
    other branches fold away (LLVM does not inline a function holding every branch by itself)."""
    _branching.add(kernel)
    return kernel


def cast_constant(value, precision):
    """``value`` in ``precision`` when it is a float (or a tuple of them), else unchanged."""
    if isinstance(value, tuple):
        return tuple(cast_constant(v, precision) for v in value)
    if not isinstance(value, float) or precision is np.float64:
        return value
    info = np.finfo(precision)
    tiny, largest = float(info.tiny), float(info.max)
    magnitude = abs(value)
    if 0.0 < magnitude < tiny:
        magnitude = tiny
    elif math.isfinite(magnitude) and magnitude > largest:
        magnitude = largest
    return precision(math.copysign(magnitude, value))


def _cast_global(value, precision):
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return value.astype(precision)
    if isinstance(value, types.ModuleType):
        return _cast_module(value, precision)
    return cast_constant(value, precision)


def _cast_module(module: types.ModuleType, precision) -> types.ModuleType:
    """``math`` and shadelab's own modules with their float constants cast; other modules unchanged."""
    if precision is np.float64 or not (module is math or module.__name__.startswith("shadelab.")):
        return module
    key = (module.__name__, precision)
    if key not in _modules:
        copy = types.ModuleType(f"{module.__name__}_{np.dtype(precision).name}")
        for name, value in vars(module).items():
            if not name.startswith("__"):
                setattr(
                    copy, name, cast_constant(value, precision) if isinstance(value, float | tuple) else value
                )
        if module is math:
            copy.sqrt = _sqrt
        _modules[key] = copy
    return _modules[key]


def _is_kernel(value) -> bool:
    return isinstance(value, CPUDispatcher) and value.py_func.__module__.startswith("shadelab.")


def variant(
    kernel: CPUDispatcher, precision: type = np.float64, constants: dict[str, int] | None = None
) -> CPUDispatcher:
    """``kernel`` compiled again from its bytecode in ``precision`` (np.float64 or np.float32), with the
    module globals named in ``constants`` fixed, its callees likewise (see the module docstring). The
    same arguments give the same dispatcher. Raises ValueError for a name not declared with
    :func:`constant`, one that no kernel reachable from ``kernel`` reads, or one that a kernel reads
    through a module attribute or under another name (which the variant could not replace)."""
    constants = dict(sorted((constants or {}).items()))
    if (kernel, precision, tuple(constants.items()), False) not in _variants:
        _check_constants(kernel, constants)
    return _compiled(kernel, precision, constants, inline=False)


def _kernel_tree(kernel: CPUDispatcher) -> list:
    """The Python functions of ``kernel`` and of every shadelab kernel it calls by name, directly or not."""
    seen, pending, functions = {kernel}, [kernel], []
    while pending:
        func = pending.pop().py_func
        functions.append(func)
        for name in func.__code__.co_names:
            value = func.__globals__.get(name)
            if _is_kernel(value) and value not in seen:
                seen.add(value)
                pending.append(value)
    return functions


def _check_constants(kernel: CPUDispatcher, constants: dict[str, int]) -> None:
    unknown = sorted(set(constants) - _constants)
    if unknown:
        raise ValueError(f"{', '.join(unknown)}: not declared with shadelab.brdf.specialize.constant")
    read = set()
    for func in _kernel_tree(kernel):
        for name in set(func.__code__.co_names) & _constants:
            if func.__globals__.get(name) != GENERIC:  # an attribute (batch.FIXED_MODEL) or a rebound name
                raise ValueError(
                    f"{func.__module__}.{func.__qualname__} reads {name} other than as the module global "
                    f"declared by specialize.constant: import it by name, so that a variant can fix it"
                )
            read.add(name)
    unread = sorted(set(constants) - read)
    if unread:
        raise ValueError(
            f"no kernel under {kernel.py_func.__qualname__} reads {', '.join(unread)} by name: a variant "
            f"can fix only the module globals a kernel names (import the constant by name)"
        )


def variant_tag(precision, constants: dict[str, int]) -> str:
    """What a variant's name adds to its kernel's: the precision (f64, f32) and each constant's value
    behind the shortest prefix that tells its name (without FIXED_) from the other declared constants',
    e.g. ``f64_D0F1MO4MU0S0``. Short, because Numba names an inlined callee's variables after the chain
    of callers' names and LLVM cuts a local name at 1024 characters: long tags made two names of a deep
    chain (raster shading -> lighting sum -> BRDF -> microfacet lobes -> ...) the same."""
    names = sorted(name.removeprefix("FIXED_") for name in _constants)

    def short(name: str) -> str:
        return next(
            (name[:k] for k in range(1, len(name)) if sum(m.startswith(name[:k]) for m in names) == 1), name
        )

    ids = "".join(f"{short(k.removeprefix('FIXED_'))}{v}" for k, v in sorted(constants.items()))
    return "_".join(
        part for part in ({"float64": "f64", "float32": "f32"}[np.dtype(precision).name], ids) if part
    )


def _compiled(kernel: CPUDispatcher, precision, constants: dict[str, int], inline: bool) -> CPUDispatcher:
    key = (kernel, precision, tuple(constants.items()), inline)
    if key in _variants:
        return _variants[key]
    func = kernel.py_func
    qualname = f"{func.__qualname__}__{variant_tag(precision, constants)}"
    code = func.__code__.replace(
        co_consts=tuple(cast_constant(c, precision) for c in func.__code__.co_consts), co_qualname=qualname
    )
    names = set(code.co_names)
    glb = {k: v for k, v in func.__globals__.items() if k.startswith("__") or k in names}
    glb.update({k: _cast_global(v, precision) for k, v in glb.items() if not k.startswith("__")})
    glb.update({k: v for k, v in constants.items() if k in names})
    clone = types.FunctionType(code, glb, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__ = qualname
    clone.__module__ = func.__module__
    clone.__doc__ = func.__doc__
    options = {k: v for k, v in kernel.targetoptions.items() if k != "nopython"}
    if inline:
        options["inline"] = "always"
    elif not isinstance(kernel._cache, NullCache):  # caching is the dispatcher's, not a target option
        options["cache"] = True
    compiled = _variants[key] = nb.njit(**options)(clone)
    # With constants, the kernels that branch on ids are inlined into their callers (the rest LLVM
    # inlines: inlining everything in Numba copies each callee's IR per call, which multiplies the
    # compile time). Callees of a parallel kernel keep their call (Numba's parfor analysis fails on inlined
    # float32 tuple constants).
    inline_branching = bool(constants) and not kernel.targetoptions.get("parallel")
    for name in names:  # after registering this variant: kernels may call each other in a cycle
        value = func.__globals__.get(name)
        if not _is_kernel(value):
            continue
        inline_callee = inline_branching and value in _branching
        if inline_callee or _reads_constants(value, precision, constants, set()):
            glb[name] = _compiled(value, precision, constants, inline_callee)
    return compiled


def _reads_constants(kernel: CPUDispatcher, precision, constants: dict[str, int], seen: set) -> bool:
    """Whether ``kernel`` needs a variant of its own: in float32 always; in float64 when it or a kernel
    it calls reads one of ``constants`` or branches on ids (which the constants fold only where it is
    inlined). The others are called as they are, not compiled again, which keeps a variant's compile
    time to the kernels the constants change."""
    if precision is not np.float64:
        return True
    func = kernel.py_func
    names = set(func.__code__.co_names)
    if names & constants.keys() or (constants and kernel in _branching):
        return True
    seen.add(kernel)
    callees = (func.__globals__.get(name) for name in names)
    return any(
        _is_kernel(c) and c not in seen and _reads_constants(c, precision, constants, seen) for c in callees
    )

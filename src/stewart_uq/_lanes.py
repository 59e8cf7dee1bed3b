"""Lanes: one kernel source for one sample or for a block of ``LANES`` samples (SIMD).

The compiled kernels (:mod:`stewart_uq._kernels`, :mod:`stewart_uq._closedloop`)
touch their work buffer only through :func:`ld` and :func:`st`, and make
data-dependent choices with :func:`select`, :func:`swap_slots`, :func:`ld_at`, :func:`st_at`,
:func:`mand`, :func:`mor`, :func:`mnot`, :func:`any_` and :func:`all_` instead of ``if``.
Numba compiles such a kernel once per argument types:

* with a 1-D float64 buffer (one sample), values are plain ``float64``,
  conditions plain ``bool``, and the primitives reduce to ``wk[i]``,
  ``a if m else b`` and so on;
* with a 2-D ``(slots, LANES)`` C-contiguous float64 buffer (slot ``k`` of
  sample ``l`` at ``[k, l]``), each value is a vector of ``LANES``
  doubles (numba type ``f64x8``, LLVM ``<8 x double>``: one AVX-512
  register, two AVX2 registers) holding the same quantity for ``LANES``
  samples, conditions are ``mask8`` lane masks, and every arithmetic operation, comparison,
  ``sqrt``, ``abs`` ... acts lane by lane.

Each lane executes exactly the IEEE operations of the one-sample code in the
same order: no reassociation, and no multiply-add contracted where the
compiler sees fit (it could contract the scalar and the vector code
differently); fused multiply-adds are written out with :func:`fma`, which is
exactly rounded in both forms.  ``sin`` and ``cos`` call the same scalar
libm per lane.  So results are bit-identical between the two forms; only
the control flow differs (both sides of a choice are computed and one
selected).  Operations mixing a vector and a scalar broadcast the scalar
(a quantity shared by all lanes, e.g. the nominal robot or the reference).

A third kind serves one sample: a *pair view* (:func:`pair`) puts two one-sample buffers side by side, so that
one call of a kernel evaluates two independent problems of the same shape, e.g. the plant's model terms at its
state and the controller's model terms at its estimate, in values of two lanes (``f64x2``: an SSE register;
``ld``/``st`` gather and scatter the two slots), again each lane bit-identical to its one-sample call.
"""

from __future__ import annotations

import math
import operator
import os
import warnings

import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.core.typing.templates import AbstractTemplate, infer_global, signature
from numba.extending import intrinsic, lower_builtin, models, overload, register_model

from . import _compile_cache


def _lanes_setting() -> int:
    """Samples per SIMD block: 8, or ``STEWART_UQ_LANES`` (a power of two from 2 to 64; tests, benchmarks).

    The width changes only how many samples run side by side: each lane's operations are the same, so every
    width gives the same bits (``benchmarks/regression.py`` with 8 and 16).
    """
    env = os.environ.get("STEWART_UQ_LANES", "").strip()
    if env in {str(2 ** k) for k in range(1, 7)}:
        return int(env)
    if env:
        warnings.warn(f"STEWART_UQ_LANES = {env!r} ignored: expected a power of two from 2 to 64 (2, 4, 8, 16, 32, "
                      "64) or unset; using 8", RuntimeWarning, stacklevel=2)
    return 8


#: Samples per SIMD block, each value an LLVM vector of LANES doubles: one AVX-512 register, two AVX2 registers
#: (on a Zen 1 CPU, which splits 256-bit operations in halves, ~10 % faster than 4).  On a 2-core AVX-512 Xeon,
#: with the block buffers aligned to cache lines, 16 and 32 lanes run at the speed of 8 within the machine's
#: noise (more latency hidden, but a 16-lane work buffer no longer fits the 48 KB L1); 8 pads small batches less
#: and compiles less code (BENCHMARKS.md, "Kernel arithmetic").
LANES = _lanes_setting()

#: Options of every compiled function: the on-disk cache, and IEEE semantics
#: for float division (``x / 0`` gives inf or nan instead of raising
#: ZeroDivisionError), which drops a zero test and branch before every
#: division and lets the code vectorise.  Degenerate inputs then show up as
#: non-finite values and failure codes, never as an exception from a kernel.
JIT = {"cache": True, "error_model": "numpy"}
#: Options of a small kernel called at several places of a larger one: compiled by numba once per argument types
#: (its front end, type inference and lowering to LLVM IR, is most of the compile time), then inlined by LLVM at
#: each call (``alwaysinline``), so that it runs as if written there.  ``inline="always"`` would instead inline
#: it in numba's IR and compile every copy again.  Inlining changes no floating-point operation: the same bits.
INLINE = {**JIT, "forceinline": True}
_compile_cache.install()  # where that cache lives and when it is valid (before the first compiled function)

__all__ = [
    "JIT", "LANES", "PAIR", "all_", "any_", "buffer", "fma", "get", "lane", "ld", "ld_at", "like", "mand", "mnot",
    "mor", "pair", "put", "select", "st", "st_at", "swap_slots", "width", "zeros",
]


class F64LanesType(types.Type):
    """``count`` float64 values side by side: one per sample of a block, or the two members of a pair."""

    def __init__(self, count: int) -> None:
        self.count = count
        super().__init__(name=f"f64x{count}")


class MaskLanesType(types.Type):
    """``count`` booleans, one per lane."""

    def __init__(self, count: int) -> None:
        self.count = count
        super().__init__(name=f"mask{count}")


#: The values of a pair (:func:`pair`): the plant and the controller's model side by side in one call.
PAIR = 2

f64v = F64LanesType(LANES)
maskv = MaskLanesType(LANES)
f64p = F64LanesType(PAIR)


def _vt(ty):  # type: ignore[no-untyped-def]
    """The LLVM vector type of a lanes type (values or masks)."""
    bits = ir.IntType(1) if isinstance(ty, MaskLanesType) else ir.DoubleType()
    return ir.VectorType(bits, ty.count)


@register_model(F64LanesType)
class _F64LanesModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):  # type: ignore[no-untyped-def]
        super().__init__(dmm, fe_type, _vt(fe_type))


@register_model(MaskLanesType)
class _MaskLanesModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):  # type: ignore[no-untyped-def]
        super().__init__(dmm, fe_type, _vt(fe_type))


_SCALARS = (types.Float, types.Integer)


def _splat(builder, v, vt):  # type: ignore[no-untyped-def]
    undef = ir.Constant(vt, ir.Undefined)
    x = builder.insert_element(undef, v, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(x, undef, ir.Constant(ir.VectorType(ir.IntType(32), vt.count), [0] * vt.count))


def _vec(context, builder, ty, val, vt):  # type: ignore[no-untyped-def]
    """``val`` of numba type ``ty`` (lanes of ``vt``'s width or a scalar number) as an LLVM vector ``vt``."""
    if isinstance(ty, F64LanesType):
        return val
    return _splat(builder, context.cast(builder, val, ty, types.float64), vt)


def _lanes_of(*tys):  # type: ignore[no-untyped-def]
    """The lanes type of an operation on values of types ``tys``: their one lanes type, the others numbers.

    None if no argument is lanes, if one is neither lanes nor a number, or if two widths differ.
    """
    found = None
    for t in tys:
        if isinstance(t, F64LanesType):
            if found is not None and t != found:
                return None
            found = t
        elif not isinstance(t, _SCALARS):
            return None
    return found


_PAIRS = ((F64LanesType, F64LanesType), (F64LanesType, types.Float), (types.Float, F64LanesType),
          (F64LanesType, types.Integer), (types.Integer, F64LanesType))


# ----------------------------------------------------------------------------- arithmetic
def _def_arith(op, instr):  # type: ignore[no-untyped-def]
    @infer_global(op)
    class _Typing(AbstractTemplate):
        def generic(self, args, kws):  # type: ignore[no-untyped-def]
            lt = _lanes_of(*args) if len(args) == 2 else None
            return None if lt is None else signature(lt, *args)

    def lower(context, builder, sig, args):  # type: ignore[no-untyped-def]
        vt = _vt(sig.return_type)
        a = _vec(context, builder, sig.args[0], args[0], vt)
        b = _vec(context, builder, sig.args[1], args[1], vt)
        return getattr(builder, instr)(a, b)

    for pair_ in _PAIRS:
        lower_builtin(op, *pair_)(lower)


for _op, _instr in (
    (operator.add, "fadd"), (operator.sub, "fsub"), (operator.mul, "fmul"), (operator.truediv, "fdiv"),
    (operator.iadd, "fadd"), (operator.isub, "fsub"), (operator.imul, "fmul"), (operator.itruediv, "fdiv"),
):
    _def_arith(_op, _instr)


@infer_global(operator.neg)
class _NegTyping(AbstractTemplate):
    def generic(self, args, kws):  # type: ignore[no-untyped-def]
        if len(args) == 1 and isinstance(args[0], F64LanesType):
            return signature(args[0], args[0])
        return None


@lower_builtin(operator.neg, F64LanesType)
def _neg(context, builder, sig, args):  # type: ignore[no-untyped-def]
    return builder.fneg(args[0])


# ----------------------------------------------------------------------------- comparisons
def _def_cmp(op, code):  # type: ignore[no-untyped-def]
    @infer_global(op)
    class _Typing(AbstractTemplate):
        def generic(self, args, kws):  # type: ignore[no-untyped-def]
            lt = _lanes_of(*args) if len(args) == 2 else None
            return None if lt is None else signature(MaskLanesType(lt.count), *args)

    def lower(context, builder, sig, args):  # type: ignore[no-untyped-def]
        vt = ir.VectorType(ir.DoubleType(), sig.return_type.count)
        a = _vec(context, builder, sig.args[0], args[0], vt)
        b = _vec(context, builder, sig.args[1], args[1], vt)
        # as numba's float comparisons: ordered, except != (true when either is NaN)
        if code == "!=":
            return builder.fcmp_unordered(code, a, b)
        return builder.fcmp_ordered(code, a, b)

    for pair_ in _PAIRS:
        lower_builtin(op, *pair_)(lower)


for _op, _code in ((operator.lt, "<"), (operator.le, "<="), (operator.gt, ">"), (operator.ge, ">="),
                   (operator.eq, "=="), (operator.ne, "!=")):
    _def_cmp(_op, _code)


# ----------------------------------------------------------------------------- math
def _vector_intrinsic(name):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        vt = _vt(sig.return_type)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vt, [vt]), f"{name}.v{vt.count}f64")
        return builder.call(fn, [args[0]])

    return codegen


@intrinsic
def _vsqrt(typingctx, x):  # type: ignore[no-untyped-def]
    return x(x), _vector_intrinsic("llvm.sqrt")


@intrinsic
def _vabs(typingctx, x):  # type: ignore[no-untyped-def]
    return x(x), _vector_intrinsic("llvm.fabs")


def _per_lane_libm(name):  # type: ignore[no-untyped-def]
    """Lane-by-lane call of the scalar libm function (the one numba calls for a float)."""

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        impl = context.get_function(getattr(math, name), signature(types.float64, types.float64))
        vt = _vt(sig.return_type)
        out = ir.Constant(vt, ir.Undefined)
        for k in range(vt.count):
            idx = ir.Constant(ir.IntType(32), k)
            out = builder.insert_element(out, impl(builder, [builder.extract_element(args[0], idx)]), idx)
        return out

    return codegen


@intrinsic
def _vsin(typingctx, x):  # type: ignore[no-untyped-def]
    return x(x), _per_lane_libm("sin")


@intrinsic
def _vcos(typingctx, x):  # type: ignore[no-untyped-def]
    return x(x), _per_lane_libm("cos")


@overload(math.sqrt)
def _ol_sqrt(x):  # type: ignore[no-untyped-def]
    if isinstance(x, F64LanesType):
        return lambda x: _vsqrt(x)
    return None


@overload(abs)
def _ol_abs(x):  # type: ignore[no-untyped-def]
    if isinstance(x, F64LanesType):
        return lambda x: _vabs(x)
    return None


@overload(math.sin)
def _ol_sin(x):  # type: ignore[no-untyped-def]
    if isinstance(x, F64LanesType):
        return lambda x: _vsin(x)
    return None


@overload(math.cos)
def _ol_cos(x):  # type: ignore[no-untyped-def]
    if isinstance(x, F64LanesType):
        return lambda x: _vcos(x)
    return None


def fma(a, b, c):  # type: ignore[no-untyped-def]
    """``a * b + c`` rounded once (IEEE 754 fused multiply-add), for numbers or lane values.

    Compiled, this is LLVM's ``llvm.fma`` (one ``vfmadd`` instruction on CPUs with FMA, the correctly rounded
    libm ``fma`` otherwise): exactly rounded, so one sample and a block give the same bits, unlike letting
    the compiler contract ``a * b + c`` where it sees fit.  In Python (no ``math.fma`` before 3.13) it is
    computed exactly in rational arithmetic and rounded once, the same value.
    """
    from fractions import Fraction

    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _fma_codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
    if isinstance(sig.return_type, F64LanesType):
        ty = _vt(sig.return_type)
        vals = [_vec(context, builder, t, v, ty) for t, v in zip(sig.args, args, strict=True)]
        name = f"llvm.fma.v{ty.count}f64"
    else:
        vals = [context.cast(builder, v, t, types.float64) for t, v in zip(sig.args, args, strict=True)]
        ty, name = ir.DoubleType(), "llvm.fma.f64"
    fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ty, [ty, ty, ty]), name)
    return builder.call(fn, vals)


def _fma_type(a, b, c):  # type: ignore[no-untyped-def]
    """The result type of ``fma(a, b, c)``: their lanes type, float64 for three numbers, None otherwise."""
    if all(isinstance(t, _SCALARS) for t in (a, b, c)):
        return types.float64
    return _lanes_of(a, b, c)


@intrinsic
def _fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    rt = _fma_type(a, b, c)
    return None if rt is None else (rt(a, b, c), _fma_codegen)


@overload(fma)
def _ol_fma(a, b, c):  # type: ignore[no-untyped-def]
    if _fma_type(a, b, c) is not None:
        return lambda a, b, c: _fma(a, b, c)
    return None


@overload(max)
def _ol_max(a, b):  # type: ignore[no-untyped-def]
    if _lanes_of(a, b) is not None:
        # numba's max of two floats: b if b > a else a
        return lambda a, b: select(b > a, b, a)
    return None


# ----------------------------------------------------------------------------- masks and selection
@intrinsic
def _vselect(typingctx, m, a, b):  # type: ignore[no-untyped-def]
    if all(isinstance(t, _SCALARS) for t in (a, b)):
        lt = F64LanesType(m.count)
    else:
        lt = _lanes_of(a, b)  # None for two widths: a typing error, not an assertion in the lowering
    if lt is None or lt.count != m.count:
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        vt = _vt(sig.return_type)
        return builder.select(args[0], _vec(context, builder, sig.args[1], args[1], vt),
                              _vec(context, builder, sig.args[2], args[2], vt))

    return lt(m, a, b), codegen


def _mask_of(a, b):  # type: ignore[no-untyped-def]
    """The mask type of a lane-wise operation on masks or booleans ``a``, ``b`` (None if widths differ)."""
    ms = {t for t in (a, b) if isinstance(t, MaskLanesType)}
    return ms.pop() if len(ms) == 1 else None


def _mask_binop(instr):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        mt = _vt(sig.return_type)
        x, y = args[0], args[1]
        if not isinstance(sig.args[0], MaskLanesType):
            x = _splat(builder, x, mt)
        if not isinstance(sig.args[1], MaskLanesType):
            y = _splat(builder, y, mt)
        return getattr(builder, instr)(x, y)

    return codegen


@intrinsic
def _mask_and(typingctx, a, b):  # type: ignore[no-untyped-def]
    mt = _mask_of(a, b)
    return None if mt is None else (mt(a, b), _mask_binop("and_"))


@intrinsic
def _mask_or(typingctx, a, b):  # type: ignore[no-untyped-def]
    mt = _mask_of(a, b)
    return None if mt is None else (mt(a, b), _mask_binop("or_"))


@intrinsic
def _mask_not(typingctx, a):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.not_(args[0])

    return a(a), codegen


def _mask_reduce(kind):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        n = sig.args[0].count
        bits = builder.bitcast(args[0], ir.IntType(n))
        if kind == "any":
            return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(n), 0))
        return builder.icmp_unsigned("==", bits, ir.Constant(ir.IntType(n), (1 << n) - 1))

    return codegen


@intrinsic
def _mask_any(typingctx, a):  # type: ignore[no-untyped-def]
    return types.boolean(a), _mask_reduce("any")


@intrinsic
def _mask_all(typingctx, a):  # type: ignore[no-untyped-def]
    return types.boolean(a), _mask_reduce("all")


def select(m, a, b):  # type: ignore[no-untyped-def]
    """``a`` where ``m`` holds, else ``b`` (lane by lane); both are evaluated."""
    return a if m else b


def mand(a, b):  # type: ignore[no-untyped-def]
    """Lane-wise ``a and b``."""
    return a and b


def mor(a, b):  # type: ignore[no-untyped-def]
    """Lane-wise ``a or b``."""
    return a or b


def mnot(a):  # type: ignore[no-untyped-def]
    """Lane-wise ``not a``."""
    return not a


def any_(m):  # type: ignore[no-untyped-def]
    """Whether ``m`` holds in any lane."""
    return bool(m)


def all_(m):  # type: ignore[no-untyped-def]
    """Whether ``m`` holds in every lane."""
    return bool(m)


@overload(select)
def _ol_select(m, a, b):  # type: ignore[no-untyped-def]
    if isinstance(m, MaskLanesType):
        return lambda m, a, b: _vselect(m, a, b)
    if isinstance(m, types.Boolean) and isinstance(a, _SCALARS) and isinstance(b, _SCALARS):
        def impl(m, a, b):  # type: ignore[no-untyped-def]
            return a if m else b
        return impl
    return None


@overload(mand)
def _ol_mand(a, b):  # type: ignore[no-untyped-def]
    if isinstance(a, MaskLanesType) or isinstance(b, MaskLanesType):
        return lambda a, b: _mask_and(a, b)
    if isinstance(a, types.Boolean) and isinstance(b, types.Boolean):
        return lambda a, b: a and b
    return None


@overload(mor)
def _ol_mor(a, b):  # type: ignore[no-untyped-def]
    if isinstance(a, MaskLanesType) or isinstance(b, MaskLanesType):
        return lambda a, b: _mask_or(a, b)
    if isinstance(a, types.Boolean) and isinstance(b, types.Boolean):
        return lambda a, b: a or b
    return None


@overload(mnot)
def _ol_mnot(a):  # type: ignore[no-untyped-def]
    if isinstance(a, MaskLanesType):
        return lambda a: _mask_not(a)
    if isinstance(a, types.Boolean):
        return lambda a: not a
    return None


@overload(any_)
def _ol_any(m):  # type: ignore[no-untyped-def]
    if isinstance(m, MaskLanesType):
        return lambda m: _mask_any(m)
    if isinstance(m, types.Boolean):
        return lambda m: m
    return None


@overload(all_)
def _ol_all(m):  # type: ignore[no-untyped-def]
    if isinstance(m, MaskLanesType):
        return lambda m: _mask_all(m)
    if isinstance(m, types.Boolean):
        return lambda m: m
    return None


# ----------------------------------------------------------------------------- buffers
def _is_block(a) -> bool:  # type: ignore[no-untyped-def]
    return isinstance(a, types.Array) and a.ndim == 2 and a.dtype == types.float64 and a.layout == "C"


def _is_flat(a) -> bool:  # type: ignore[no-untyped-def]
    return isinstance(a, types.Array) and a.ndim == 1


def _is_flat_f64(a) -> bool:  # type: ignore[no-untyped-def]
    return _is_flat(a) and a.dtype == types.float64 and a.layout == "C"


def _is_pair(a) -> bool:  # type: ignore[no-untyped-def]
    """A pair view (:func:`pair`): ``(buffer_0, base_0, buffer_1, base_1)``, 1-D float64 buffers, int64 bases."""
    return (isinstance(a, types.BaseTuple) and len(a) == 4 and _is_flat_f64(a[0]) and _is_flat_f64(a[2])
            and a[1] == types.int64 and a[3] == types.int64)


@njit(inline="always", **JIT)
def pair(a0, base0, a1, base1):  # type: ignore[no-untyped-def]
    """Two one-sample buffers as one of two lanes: slot ``i`` is ``(a0[base0 + i], a1[base1 + i])``.

    A kernel given pairs evaluates two samples (e.g. the plant at its state and the controller's model at
    its estimate) in one call, each lane's arithmetic that of the one-sample call, with values of
    :data:`PAIR` lanes (an SSE register); ``ld`` and ``st`` gather and scatter the two slots.  The two
    samples' data must have the same layout relative to their bases.
    """
    return (a0, np.int64(base0), a1, np.int64(base1))


def _kind(a):  # type: ignore[no-untyped-def]
    """The values a buffer of numba type ``a`` holds: float64, or a lanes type (block, pair); None otherwise."""
    if _is_block(a):
        return f64v
    if _is_pair(a):
        return f64p
    if _is_flat(a):
        return types.float64
    return None


def _slot_pointer(context, builder, aty, aval, idx):  # type: ignore[no-untyped-def]
    """Address of slot ``idx`` of a (slots, LANES) C-contiguous block: ``data + idx * LANES`` doubles.

    Slot indices are never negative and always in range (fixed buffer
    layouts), so there is no wraparound or bounds check.
    """
    ary = context.make_array(aty)(context, builder, aval)
    off = builder.mul(idx, ir.Constant(idx.type, LANES))
    return builder.bitcast(builder.gep(ary.data, [off]), _vt(f64v).as_pointer())


def _scalar_pointer(context, builder, aty, aval, idx):  # type: ignore[no-untyped-def]
    """Address of element ``idx`` of a 1-D C-contiguous array, without the wraparound check of ``a[i]``."""
    ary = context.make_array(aty)(context, builder, aval)
    return builder.gep(ary.data, [idx])


def _pair_pointers(context, builder, pty, pval, ity, idx):  # type: ignore[no-untyped-def]
    """Addresses of slot ``idx`` in the two buffers of a pair view."""
    i = context.cast(builder, idx, ity, types.int64)
    out = []
    for m in (0, 2):
        base = builder.extract_value(pval, m + 1)
        out.append(_scalar_pointer(context, builder, pty[m], builder.extract_value(pval, m), builder.add(base, i)))
    return out


@intrinsic
def _vload(typingctx, a, i):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.load(_slot_pointer(context, builder, sig.args[0], args[0], args[1]), align=8)

    return f64v(a, i), codegen


@intrinsic
def _vstore(typingctx, a, i, v):  # type: ignore[no-untyped-def]
    if not (isinstance(v, _SCALARS) or v == f64v):
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        builder.store(_vec(context, builder, sig.args[2], args[2], _vt(f64v)),
                      _slot_pointer(context, builder, sig.args[0], args[0], args[1]), align=8)
        return context.get_dummy_value()

    return types.none(a, i, v), codegen


@intrinsic
def _pload(typingctx, a, i):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        out = ir.Constant(_vt(f64p), ir.Undefined)
        for k, ptr in enumerate(_pair_pointers(context, builder, sig.args[0], args[0], sig.args[1], args[1])):
            out = builder.insert_element(out, builder.load(ptr), ir.Constant(ir.IntType(32), k))
        return out

    return f64p(a, i), codegen


@intrinsic
def _pstore(typingctx, a, i, v):  # type: ignore[no-untyped-def]
    if not (isinstance(v, _SCALARS) or v == f64p):
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        vec = _vec(context, builder, sig.args[2], args[2], _vt(f64p))
        for k, ptr in enumerate(_pair_pointers(context, builder, sig.args[0], args[0], sig.args[1], args[1])):
            builder.store(builder.extract_element(vec, ir.Constant(ir.IntType(32), k)), ptr)
        return context.get_dummy_value()

    return types.none(a, i, v), codegen


@intrinsic
def _sload(typingctx, a, i):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.load(_scalar_pointer(context, builder, sig.args[0], args[0], args[1]))

    return types.float64(a, i), codegen


@intrinsic
def _sstore(typingctx, a, i, v):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        val = context.cast(builder, args[2], sig.args[2], types.float64)
        builder.store(val, _scalar_pointer(context, builder, sig.args[0], args[0], args[1]))
        return context.get_dummy_value()

    return types.none(a, i, v), codegen


@intrinsic
def _vlane(typingctx, v, k):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.extract_element(args[0], builder.trunc(args[1], ir.IntType(32)))

    return types.float64(v, k), codegen


@intrinsic
def _vsplat_like(typingctx, a, x):  # type: ignore[no-untyped-def]
    """The number ``x`` in every lane of a value of buffer ``a``'s kind (a block or a pair)."""
    lt = _kind(a)
    if not isinstance(lt, F64LanesType) or not (isinstance(x, _SCALARS) or x == lt):  # a number, or lt itself
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return _vec(context, builder, sig.args[1], args[1], _vt(sig.return_type))

    return lt(a, x), codegen


def ld(a, i):  # type: ignore[no-untyped-def]
    """Slot ``i`` of a buffer: ``a[i]`` (1-D), the ``LANES`` values ``a[i, :]`` (block), or a pair's two."""
    return a[i]


def st(a, i, v):  # type: ignore[no-untyped-def]
    """Store ``v`` in slot ``i`` (a scalar ``v`` goes to every lane of a block or pair)."""
    a[i] = v


def like(a, x):  # type: ignore[no-untyped-def]
    """The number ``x`` as a value of buffer ``a``'s kind (float64, or broadcast to the lanes)."""
    return float(x)


def lane(v, k):  # type: ignore[no-untyped-def]
    """Lane ``k`` of a lane value (a scalar is its own lane 0)."""
    return v


@overload(ld)
def _ol_ld(a, i):  # type: ignore[no-untyped-def]
    if _is_block(a):
        return lambda a, i: _vload(a, i)
    if _is_pair(a):
        return lambda a, i: _pload(a, i)
    if _is_flat_f64(a):
        return lambda a, i: _sload(a, i)
    return None


@overload(st)
def _ol_st(a, i, v):  # type: ignore[no-untyped-def]
    if _is_block(a):
        return lambda a, i, v: _vstore(a, i, v)
    if _is_pair(a) and a[0].mutable and a[2].mutable:
        return lambda a, i, v: _pstore(a, i, v)
    if _is_flat_f64(a) and a.mutable:
        return lambda a, i, v: _sstore(a, i, v)
    return None


@overload(like)
def _ol_like(a, x):  # type: ignore[no-untyped-def]
    if _is_block(a) or _is_pair(a):
        return lambda a, x: _vsplat_like(a, x)
    if _is_flat(a):
        return lambda a, x: float(x)
    return None


@overload(lane)
def _ol_lane(v, k):  # type: ignore[no-untyped-def]
    if isinstance(v, F64LanesType):
        return lambda v, k: _vlane(v, k)
    if isinstance(v, _SCALARS):
        return lambda v, k: float(v)
    return None


def swap_slots(a, i, j, count):  # type: ignore[no-untyped-def]
    """Exchange slots ``i .. i + count - 1`` with ``j .. j + count - 1`` (nothing where ``j == i``).

    ``i`` is an integer; ``j`` an integer too, or a slot index per sample (a lane value holding
    an integer), e.g. a pivot row.  When all lanes of a block agree on ``j``
    (the usual case: the pivoting of this robot's Jacobian does not change
    along a trajectory) the rows move as whole vectors; otherwise lane by lane.
    """
    jj = int(j)
    if jj != i:
        for c in range(count):
            t = a[i + c]
            a[i + c] = a[jj + c]
            a[jj + c] = t


@overload(swap_slots)
def _ol_swap_slots(a, i, j, count):  # type: ignore[no-untyped-def]
    if _is_block(a) and j == f64v:
        def impl(a, i, j, count):  # type: ignore[no-untyped-def]
            j0 = _vlane(j, 0)
            if _mask_all(j == j0):
                swap_slots(a, i, int(j0), count)  # whole vectors (the integer offset's path below)
            else:
                for lane_ in range(LANES):
                    jj = int(_vlane(j, lane_))
                    if jj != i:
                        for c in range(count):
                            t = a[i + c, lane_]
                            a[i + c, lane_] = a[jj + c, lane_]
                            a[jj + c, lane_] = t
        return impl
    if _is_block(a) and isinstance(j, types.Integer):
        def impl_bi(a, i, j, count):  # type: ignore[no-untyped-def]
            if j != i:
                for c in range(count):
                    x = _vload(a, i + c)
                    _vstore(a, i + c, _vload(a, j + c))
                    _vstore(a, j + c, x)
        return impl_bi
    if _is_flat(a) and isinstance(j, _SCALARS):
        def impl(a, i, j, count):  # type: ignore[no-untyped-def]
            jj = int(j)
            if jj != i:
                for c in range(count):
                    t = a[i + c]
                    a[i + c] = a[jj + c]
                    a[jj + c] = t
        return impl
    return None


@intrinsic
def _vinsert(typingctx, v, k, x):  # type: ignore[no-untyped-def]
    """The block value ``v`` with the number ``x`` in lane ``k``."""
    if v != f64v:
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        val = context.cast(builder, args[2], sig.args[2], types.float64)
        return builder.insert_element(args[0], val, builder.trunc(args[1], ir.IntType(32)))

    return f64v(v, k, x), codegen


def ld_at(a, i, j):  # type: ignore[no-untyped-def]
    """Slot ``i + j`` of a buffer, ``j`` a slot offset per sample (a lane value holding an integer, e.g. an entry
    of a row permutation): a gather of independent loads, where :func:`swap_slots` moves slots one after the other.

    When all lanes of a block agree on ``j`` (the usual case) the slot is loaded as one vector; otherwise lane by
    lane.
    """
    return a[i + int(j)]


def st_at(a, i, j, v):  # type: ignore[no-untyped-def]
    """Store ``v`` in slot ``i + j``, ``j`` a slot offset per sample (the scatter of :func:`ld_at`)."""
    a[i + int(j)] = v


@overload(ld_at)
def _ol_ld_at(a, i, j):  # type: ignore[no-untyped-def]
    if _is_block(a) and j == f64v:
        def impl_b(a, i, j):  # type: ignore[no-untyped-def]
            j0 = _vlane(j, 0)
            out = _vload(a, i + int(j0))
            if not _mask_all(j == j0):
                for lane_ in range(1, LANES):
                    out = _vinsert(out, lane_, a[i + int(_vlane(j, lane_)), lane_])
            return out
        return impl_b
    if _is_flat_f64(a) and isinstance(j, _SCALARS):
        return lambda a, i, j: _sload(a, i + int(j))
    return None


@overload(st_at)
def _ol_st_at(a, i, j, v):  # type: ignore[no-untyped-def]
    if _is_block(a) and j == f64v:
        def impl_b(a, i, j, v):  # type: ignore[no-untyped-def]
            j0 = _vlane(j, 0)
            if _mask_all(j == j0):
                _vstore(a, i + int(j0), v)
            else:
                for lane_ in range(LANES):
                    a[i + int(_vlane(j, lane_)), lane_] = lane(v, lane_)
        return impl_b
    if _is_flat_f64(a) and a.mutable and isinstance(j, _SCALARS):
        return lambda a, i, j, v: _sstore(a, i + int(j), v)
    return None


# ----------------------------------------------------------------------------- per-sample access (drivers)
def width(a):  # type: ignore[no-untyped-def]
    """Samples held by a buffer of ``a``'s kind: 1 (1-D), ``LANES`` (block) or ``PAIR`` (pair view)."""
    return 1


def buffer(a, slots):  # type: ignore[no-untyped-def]
    """A new uninitialised buffer of ``slots`` slots of ``a``'s kind: ``(slots,)`` or ``(slots, LANES)``."""
    return np.empty(slots)


def zeros(a, slots):  # type: ignore[no-untyped-def]
    """A new zero buffer of ``slots`` slots of ``a``'s kind."""
    return np.zeros(slots)


def get(a, i, k):  # type: ignore[no-untyped-def]
    """Slot ``i`` of sample ``k`` of a buffer (``a[i]`` for the one sample of a 1-D buffer)."""
    return a[i]


def put(a, i, k, x):  # type: ignore[no-untyped-def]
    """Store the number ``x`` in slot ``i`` of sample ``k`` only."""
    a[i] = x


@overload(width)
def _ol_width(a):  # type: ignore[no-untyped-def]
    if _is_block(a):
        return lambda a: LANES
    if _is_pair(a):
        return lambda a: PAIR
    if _is_flat(a):
        return lambda a: 1
    return None


#: Alignment of a block buffer [bytes]: a cache line, so that no vector of lanes straddles two (numba's arrays are
#: aligned to 32 bytes or less; a process whose work buffer started 32 bytes into a line split every 64-byte load
#: and store and ran about 25 % slower, BENCHMARKS.md "Kernel arithmetic").
BLOCK_ALIGN = 64


@njit(inline="always", **JIT)
def _aligned_block(slots):  # type: ignore[no-untyped-def]
    """An uninitialised ``(slots, LANES)`` block whose data start on a ``BLOCK_ALIGN`` boundary."""
    pad = BLOCK_ALIGN // 8
    flat = np.empty(slots * LANES + pad)
    off = ((BLOCK_ALIGN - flat.ctypes.data % BLOCK_ALIGN) % BLOCK_ALIGN) // 8
    return flat[off:off + slots * LANES].reshape((slots, LANES))


@overload(buffer)
def _ol_buffer(a, slots):  # type: ignore[no-untyped-def]
    if _is_block(a):
        return lambda a, slots: _aligned_block(slots)
    if _is_flat(a):
        return lambda a, slots: np.empty(slots)
    return None


@overload(zeros)
def _ol_zeros(a, slots):  # type: ignore[no-untyped-def]
    if _is_block(a):
        def impl_b(a, slots):  # type: ignore[no-untyped-def]
            b = _aligned_block(slots)
            b[:] = 0.0
            return b
        return impl_b
    if _is_flat(a):
        return lambda a, slots: np.zeros(slots)
    return None


@overload(get)
def _ol_get(a, i, k):  # type: ignore[no-untyped-def]
    if _is_block(a):
        return lambda a, i, k: a[i, k]
    if _is_flat(a):
        return lambda a, i, k: a[i]
    return None


@overload(put)
def _ol_put(a, i, k, x):  # type: ignore[no-untyped-def]
    if _is_block(a):
        def impl_b(a, i, k, x):  # type: ignore[no-untyped-def]
            a[i, k] = x
        return impl_b
    if _is_flat(a):
        def impl_f(a, i, k, x):  # type: ignore[no-untyped-def]
            a[i] = x
        return impl_f
    return None

"""Borrowed array views: no reference counting on arrays whose owner outlives the view."""

from __future__ import annotations


from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def borrowed(typingctx, arr):
    """A view of ``arr`` that does not own it (no NRT meminfo): only for arrays whose owner
    outlives the view (the arguments of the function that makes it).

    Why: numba gives every array argument of an inlined helper its own reference, an atomic
    increment and decrement per array per call. In the closed loop (a right-hand side of
    eight arrays, four times per RK4 step) that was 30 % of a step (perf: NRT_incref and
    NRT_decref). On a view without meminfo both are a null test LLVM folds away. The
    arithmetic is untouched: results stay bit-for-bit those of the owning arrays."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        view = context.make_array(signature.args[0])(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        return view._getvalue()

    return arr(arr), codegen

# Inserted into a copy of heli_core/kernel.py by bench/bench_kernel_variants.py (not imported).
# libm's exp called directly: its address registered as a symbol and called from the IR, past
# numba's `numba_exp` wrapper and the PLT (the same function, so the same results).
import ctypes  # noqa: E402
import ctypes.util  # noqa: E402

import llvmlite.binding as _llvm_binding  # noqa: E402

_LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
_llvm_binding.add_symbol("helitune_bench_libm_exp", ctypes.cast(_LIBM.exp, ctypes.c_void_p).value)


@intrinsic
def libm_exp(typingctx, x):
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        fnty = llvm_ir.FunctionType(llvm_ir.DoubleType(), [llvm_ir.DoubleType()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "helitune_bench_libm_exp")
        return builder.call(fn, args)

    return types.float64(types.float64), codegen

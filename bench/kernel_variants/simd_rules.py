# Inserted into a copy of heli_core/kernel.py by bench/bench_kernel_variants.py (not imported).
# The firing strengths of one candidate's 7 rules on one 8-lane vector, written in LLVM IR.
_F64 = llvm_ir.DoubleType()
_V8 = llvm_ir.VectorType(_F64, 8)
_I64V8 = llvm_ir.VectorType(llvm_ir.IntType(64), 8)
EXP_LOG2E = 1.4426950408889634
EXP_LN2_HI = 0.6931471803691238  # ln 2 split so that k * EXP_LN2_HI is exact for |k| < 2^11
EXP_LN2_LO = 1.9082149292705877e-10
EXP_ROUND = 6755399441055744.0  # 1.5 * 2^52: x + EXP_ROUND - EXP_ROUND rounds x to an integer
EXP_TAYLOR = tuple(1.0 / math.factorial(n) for n in range(14))  # exp(r), |r| <= ln2 / 2: < 1 ulp


def _splat(value: float):
    return llvm_ir.Constant(_V8, [value] * 8)


def _vector_intrinsic(builder, name: str, ret, args):
    fn = cgutils.get_or_insert_function(builder.module, llvm_ir.FunctionType(ret, [a.type for a in args]), name)
    return builder.call(fn, args)


def _vector_exp(builder, x):
    """exp of 8 lanes in [FIRING_CUTOFF, 0]: 2^k exp(r), r = x - k ln2, a degree-13 Taylor
    polynomial in fused multiply-adds (relative error below one ulp on that range)."""
    x = _vector_intrinsic(builder, "llvm.maxnum.v8f64", _V8, [x, _splat(FIRING_CUTOFF)])
    kf = builder.fsub(builder.fadd(builder.fmul(x, _splat(EXP_LOG2E)), _splat(EXP_ROUND)), _splat(EXP_ROUND))
    r = builder.fsub(builder.fsub(x, builder.fmul(kf, _splat(EXP_LN2_HI))), builder.fmul(kf, _splat(EXP_LN2_LO)))
    def fma(a, b, c):
        return _vector_intrinsic(builder, "llvm.fma.v8f64", _V8, [a, b, c])

    # Estrin's scheme: four levels of independent multiply-adds instead of a chain of 13
    r2 = builder.fmul(r, r)
    r4 = builder.fmul(r2, r2)
    r8 = builder.fmul(r4, r4)
    q = [fma(_splat(EXP_TAYLOR[2 * j + 1]), r, _splat(EXP_TAYLOR[2 * j])) for j in range(7)]
    s = [fma(q[1], r2, q[0]), fma(q[3], r2, q[2]), fma(q[5], r2, q[4]), q[6]]
    t = [fma(s[1], r4, s[0]), fma(s[3], r4, s[2])]
    p = fma(t[1], r8, t[0])
    k = builder.fptosi(kf, _I64V8)
    bits = builder.shl(builder.add(k, llvm_ir.Constant(_I64V8, [1023] * 8)), llvm_ir.Constant(_I64V8, [52] * 8))
    return builder.fmul(p, builder.bitcast(bits, _V8))


@intrinsic
def _firing_simd(typingctx, x1, x2, coef, phi):
    """fuzzy_firing's arithmetic on one 8-lane vector (7 rules and a pad lane that never
    fires): the same log strengths, max, cutoff and in-order sum as the scalar loop; only the
    exponential differs (_vector_exp instead of libm's exp: below one ulp apart)."""
    if not (isinstance(coef, types.Array) and isinstance(phi, types.Array)):
        return None

    def codegen(context, builder, signature, args):
        x1v, x2v, coef_arr, phi_arr = args
        coef_data = context.make_array(signature.args[2])(context, builder, coef_arr).data
        phi_data = context.make_array(signature.args[3])(context, builder, phi_arr).data
        c = _splat(0.0)
        d = _splat(0.0)
        for i in range(N_RULES):
            idx = llvm_ir.Constant(llvm_ir.IntType(32), i)
            c = builder.insert_element(c, builder.load(builder.gep(coef_data, [llvm_ir.Constant(llvm_ir.IntType(64), C_CE + i)])), idx)
            d = builder.insert_element(d, builder.load(builder.gep(coef_data, [llvm_ir.Constant(llvm_ir.IntType(64), C_CDE + i)])), idx)
        undef = llvm_ir.Constant(_V8, llvm_ir.Undefined)
        zero_mask = llvm_ir.Constant(llvm_ir.VectorType(llvm_ir.IntType(32), 8), [0] * 8)
        x1s = builder.shuffle_vector(builder.insert_element(undef, x1v, llvm_ir.Constant(llvm_ir.IntType(32), 0)), undef, zero_mask)
        x2s = builder.shuffle_vector(builder.insert_element(undef, x2v, llvm_ir.Constant(llvm_ir.IntType(32), 0)), undef, zero_mask)
        z = builder.fsub(builder.fadd(builder.fmul(x1s, c), builder.fmul(x2s, d)),
                         builder.fmul(_splat(0.5), builder.fadd(builder.fmul(c, c), builder.fmul(d, d))))
        pad = llvm_ir.Constant(llvm_ir.IntType(32), N_RULES)
        z = builder.insert_element(z, llvm_ir.Constant(_F64, float("-inf")), pad)
        zmax = _vector_intrinsic(builder, "llvm.vector.reduce.fmax.v8f64", _F64, [z])
        zmax_s = builder.shuffle_vector(builder.insert_element(undef, zmax, llvm_ir.Constant(llvm_ir.IntType(32), 0)), undef, zero_mask)
        gap = builder.fsub(z, zmax_s)
        fires = builder.fcmp_ordered(">", gap, _splat(FIRING_CUTOFF))
        p = builder.select(fires, _vector_exp(builder, gap), _splat(0.0))
        def halves(v, width):
            lo = builder.shuffle_vector(v, undef, llvm_ir.Constant(llvm_ir.VectorType(llvm_ir.IntType(32), 8), list(range(width)) + [0] * (8 - width)))
            hi = builder.shuffle_vector(v, undef, llvm_ir.Constant(llvm_ir.VectorType(llvm_ir.IntType(32), 8), list(range(width, 2 * width)) + [0] * (8 - width)))
            return builder.fadd(lo, hi)
        total = builder.extract_element(halves(halves(halves(p, 4), 2), 1), llvm_ir.Constant(llvm_ir.IntType(32), 0))
        inv = builder.fdiv(llvm_ir.Constant(_F64, 1.0), total)
        for i in range(N_RULES):
            value = builder.fmul(builder.extract_element(p, llvm_ir.Constant(llvm_ir.IntType(32), i)), inv)
            builder.store(value, builder.gep(phi_data, [llvm_ir.Constant(llvm_ir.IntType(64), i)]))
        return context.get_dummy_value()

    return types.none(types.float64, types.float64, coef, phi), codegen

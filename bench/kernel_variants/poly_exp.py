# Inserted into a copy of heli_core/kernel.py by bench/bench_kernel_variants.py (not imported).
# exp on [FIRING_CUTOFF, 0] as 2^k p(r), r = x - k ln 2, a degree-13 Taylor polynomial
# (below one ulp of libm's exp on that range): the one bench/firing_lanes.py vectorizes.
from firing_lanes import _exp as poly_exp  # noqa: E402

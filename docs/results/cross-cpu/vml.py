"""Calls MKL VML vsSqrt (what torch.sqrt runs) and sgemm on fixed inputs; prints the number of
results that are not correctly rounded and a hash, plus the CBWR branch MKL reports."""
import ctypes, os, sys, hashlib, struct, array, math
lib = ctypes.CDLL(os.path.expanduser("~/.cache/turtlenav/torch-2.15.0/torch/lib/libtorch_cpu.so"), mode=ctypes.RTLD_GLOBAL)
n = 10950
# deterministic inputs in [0,1): k/2^24 scrambled
xs = [((i * 2654435761) % (1 << 24)) / float(1 << 24) for i in range(n)]
a = (ctypes.c_float * n)(*xs); y = (ctypes.c_float * n)()
lib.vsSqrt(ctypes.c_int(n), a, y)
f32 = lambda v: struct.unpack("f", struct.pack("f", v))[0]
bad = sum(1 for i in range(n) if y[i] != f32(math.sqrt(a[i])))   # f64 sqrt rounded: correctly rounded f32
hs = hashlib.sha1(bytes(y)).hexdigest()[:12]
g = lib.mkl_serv_cbwr_get; g.restype = ctypes.c_int; g.argtypes = [ctypes.c_int]
print(f"vsSqrt: {bad} of {n} not correctly rounded, hash {hs}; cbwr branch {g(1)}; env {[k+'='+v for k,v in os.environ.items() if k.startswith('MKL')]}")

"""Hashes the outputs of the libtorch CPU ops trainer-host uses, on fixed inputs of its shapes.
Inputs come from numpy's PCG64 (bit-exact everywhere), not from torch's RNG kernels."""
import hashlib, sys, numpy as np, torch
import torch.nn.functional as F
torch.set_num_threads(1)
rng = np.random.default_rng(12345)
def T(*shape, lo=-1.0, hi=1.0):
    return torch.from_numpy(rng.uniform(lo, hi, size=shape).astype(np.float32))
def h(t): return hashlib.sha1(t.detach().contiguous().numpy().tobytes()).hexdigest()[:12]
B = 64
x, w1, b1 = T(B, 28), T(64, 28), T(64)
w2, b2 = T(128, 64), T(128)
w6, b6 = T(6, 128), T(6)
fold = T(5, 6)
g6, g128, g64 = T(B, 6), T(B, 128), T(B, 64)
m, v, grad = T(10950), T(10950, lo=0, hi=1), T(10950)
q = T(B, 5, lo=-50, hi=50)
res = {}
h1 = F.linear(x, w1, b1); res["linear 64x28->64 (addmm)"] = h(h1)
a1 = h1.relu(); res["relu"] = h(a1)
h2 = F.linear(a1, w2, b2); res["linear 64->128"] = h(h2)
a2 = h2.relu()
h6 = F.linear(a2, w6, b6); res["linear 128->6"] = h(h6)
res["mm fold (64x6 @ 6x5)"] = h(h6.mm(fold.t()))
res["linear 1-D input (addmv)"] = h(F.linear(x[0], w1, b1))
res["mm g^T h (128x64 @ 64x64)"] = h(g128.t().mm(a1))
res["mm g W (64x128 @ 128x64)"] = h(g128.mm(w2))
res["mm g6 W6"] = h(g6.mm(w6))
res["sum dim0 (bias grad)"] = h(g128.sum(0))
res["mean dim -1 keepdim"] = h(h6[:, 1:].mean(-1, keepdim=True))
res["sum all"] = h(g128.sum())
res["threshold_backward"] = h(torch.ops.aten.threshold_backward(g128, h2, 0.0))
res["abs"] = h(q.abs()); res["exp"] = h((q / 50).exp()); res["log"] = h(q.abs().add(1e-3).log())
res["pow 0.6"] = h(q.abs().pow(0.6)); res["sqrt"] = h(v.sqrt()); res["clamp"] = h(q.clamp(-1, 1))
res["softmax"] = h(torch.softmax(q / 0.03, -1)); res["log_softmax"] = h(torch.log_softmax(q / 0.03, -1))
res["logsumexp"] = h(torch.logsumexp(q / 0.03, -1)); res["tanh"] = h(q.tanh())
mm_ = m.clone(); mm_.lerp_(grad, 0.1); res["lerp_ 0.1"] = h(mm_)
vv = v.clone(); vv.mul_(0.999).addcmul_(grad, grad, value=0.001); res["mul_ addcmul_"] = h(vv)
den = v.sqrt().div_(0.3).add_(1e-8); p = m.clone(); p.addcdiv_(m, den, value=-2.5e-4); res["adam addcdiv"] = h(p)
res["rsqrt"] = h(v.rsqrt()); res["reciprocal(rsqrt)"] = h(v.rsqrt().reciprocal()); res["v*rsqrt(v)"] = h(v * v.rsqrt())
res["div"] = h(m / den); res["mul"] = h(m * v); res["add"] = h(m + v)
for k, val in res.items(): print(f"{val}  {k}")
print("capability", torch.backends.cpu.get_cpu_capability(), file=sys.stderr)

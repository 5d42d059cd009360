import sys, numpy as np, torch
torch.set_num_threads(1)
rng = np.random.default_rng(12345)
v = rng.uniform(0, 1, size=10950).astype(np.float32)
ref = np.sqrt(v.astype(np.float64)).astype(np.float32)   # correctly rounded
out = {}
out["sqrt"] = torch.from_numpy(v).sqrt().numpy()
out["rsqrt"] = torch.from_numpy(v).rsqrt().numpy()
out["pow0.5"] = torch.from_numpy(v).pow(0.5).numpy()
out["exp"] = torch.from_numpy(v).exp().numpy()
out["log"] = torch.from_numpy(v).log().numpy()
np.savez(sys.argv[1], v=v, **out)
for k in ("sqrt", "pow0.5"):
    d = out[k] != ref
    print(k, "differs from correctly rounded in", int(d.sum()), "of", v.size,
          "max ulp", int(np.abs(out[k].view(np.int32).astype(np.int64) - ref.view(np.int32)).max()))
print("capability", torch.backends.cpu.get_cpu_capability())

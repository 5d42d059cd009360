#!/usr/bin/env python3
"""cmp.py A B: compare two run dirs: metrics.csv without time/wall_s, then checkpoint tensor CRCs."""
import csv, json, struct, sys
def metrics(d):
    rows = list(csv.reader(open(f"{d}/metrics.csv")))
    h = rows[0]; i = h.index("time/wall_s")
    return h, [[c for j, c in enumerate(r) if j != i] for r in rows[1:]], [c for j,c in enumerate(h) if j!=i]
def ckpt(d):
    b = open(f"{d}/checkpoint.safetensors", "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    st = json.loads(json.loads(b[8:8 + n])["__metadata__"]["state"])
    st.pop("wall_s"); return st
def compare(a, b):
    _, ra, h = metrics(a); _, rb, _ = metrics(b)
    if len(ra) != len(rb): return f"row count {len(ra)} vs {len(rb)}"
    for ea, eb in zip(ra, rb):
        if ea != eb:
            cols = [h[j] for j in range(len(h)) if ea[j] != eb[j]]
            return f"ep {ea[0]}: {' '.join(cols)}"
    ca, cb = ckpt(a), ckpt(b)
    if ca != cb:
        diff = [k for k in ca["crc"] if ca["crc"][k] != cb["crc"].get(k)]
        other = [k for k in ca if k != "crc" and ca[k] != cb.get(k)]
        return "metrics same; checkpoint differs: " + " ".join(diff + other)
    return "IDENTICAL"
if __name__ == "__main__":
    print(compare(sys.argv[1], sys.argv[2]))

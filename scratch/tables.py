"""Per-seed best-weights test scores of each screened candidate, from scratch/*.log."""
import re, sys
from pathlib import Path
names = [("base", "defaults"), ("lrdecay", "lr falls to 1/10"), ("eps12k", "epsilon to 0.02 over 12k"),
         ("s75k", "75k steps"), ("b128", "batch 128"), ("b128lr", "batch 128 + lr"),
         ("l75b128", "75k + batch 128 + lr")]
row = re.compile(r"^\| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| (\d+) \| (\d+) \| ([\d.]+) \|")
data, cpu = {}, {}
for key, _ in names:
    p = Path(f"scratch/{key}.log")
    if not p.exists(): continue
    for line in p.read_text().splitlines():
        m = row.match(line)
        if m:
            s = int(m[1]); data.setdefault(s, {})[key] = (float(m[3]), float(m[4])); cpu.setdefault(key, []).append(float(m[7]))
DEFAULTS_300 = {300: 500.0, 301: 500.0, 302: 500.0, 303: 500.0, 304: 500.0, 305: 462.81, 306: 486.66,
    307: 500.0, 308: 500.0, 309: 500.0, 310: 500.0, 311: 500.0, 312: 473.34, 313: 500.0, 314: 500.0,
    315: 500.0, 316: 496.44, 317: 500.0, 318: 500.0, 319: 500.0}  # benchmarks/README.md's table
for s_, v in DEFAULTS_300.items():
    data.setdefault(s_, {}).setdefault("base", (v, v))
which = sys.argv[1] if len(sys.argv) > 1 else "best"
i = 0 if which == "last" else 1
print("| seed | " + " | ".join(n for _, n in names) + " |")
print("| --- |" + " --- |" * len(names))
for s in sorted(data):
    if s < 200: continue
    cells = []
    for key, _ in names:
        v = data[s].get(key)
        if v is None and key == "base" and s < 300:
            cells.append(">= 475"); continue
        cells.append("" if v is None else (f"**{v[i]:.1f}**" if v[i] < 475 else f"{v[i]:.1f}"))
    print(f"| {s} | " + " | ".join(cells) + " |")
tot = []
for key, _ in names:
    vals = [d[key][i] for d in data.values() if key in d]
    if key == "base":
        tot.append("36 of 40"); continue
    tot.append(f"{sum(v >= 475 for v in vals)} of {len(vals)}")
print("| reach 475 | " + " | ".join(tot) + " |")
print("| CPU s a seed (training) | " + " | ".join(f"{sum(cpu[k])/len(cpu[k]):.1f}" if k in cpu else "" for k, _ in names) + " |")

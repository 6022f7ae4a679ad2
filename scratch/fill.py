"""Fill the README subsection's tables from the logs."""
import re
from pathlib import Path
import numpy as np
from qlearn.statistics import summary

row = re.compile(r"^\| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| (\d+) \| (\d+) \| ([\d.]+) \|")

def rows(name):
    out = {}
    for line in Path(f"scratch/{name}.log").read_text().splitlines():
        m = row.match(line)
        if m:
            out[int(m[1])] = line
    return out

def table(lines):
    head = ("| seed | last eval. (validation) | last (test) | best (test) | best at step | wall s | CPU s |\n"
            "| --- | --- | --- | --- | --- | --- | --- |")
    return head + "\n" + "\n".join(lines[s] for s in sorted(lines))

def stats(lines, col):
    v = [float(row.match(l)[col]) for l in lines.values()]
    s = summary(v, seed=0)
    return (f"{sum(x >= 475 for x in v)} of {len(v)}", f"{s['iqm']:.1f} [{s['ci_low']:.1f}, {s['ci_high']:.1f}]",
            f"{s['median']:.1f}", f"{s['min']:.1f}", sum(float(row.match(l)[7]) for l in lines.values()))

if __name__ == "__main__":
    import sys
    name = sys.argv[1]
    lines = rows(name)
    if len(sys.argv) > 2:
        keep = set()
        for part in sys.argv[2].split(","):
            a, _, b = part.partition("-"); keep |= set(range(int(a), int(b or a) + 1))
        lines = {s: l for s, l in lines.items() if s in keep}
    print(table(lines))
    for col, w in ((3, "last"), (4, "best")):
        print(w, stats(lines, col))

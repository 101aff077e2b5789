#!/usr/bin/env python3
"""Writes the chain of N masses as an mpsim problem (standard library only).

usage: gen_chain.py N [--tr] > chain.dyn

Mass i (m = 1) hangs on spring i (k = 100) and damper i (b = 0.5) from mass i-1 (the first from
the frame); a 1 N step force pulls the last mass. Each mass is three elements (C, L, G), so the
file has 3N + 2 elements. Used by the front-end benchmark (bench/front.sh) and, with a transient
section, by the chain benchmark of the simulator core.
"""
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    n = int(sys.argv[1])
    out = sys.stdout
    out.write(f"*: chain of {n} masses\n*SYSTEM;\n")
    out.write("m = 1; ::[kg] mass of each body\nk = 100; ::[N/m] stiffness of each spring\n")
    out.write("b = 0.5; ::[N.s/m] damping of each damper\nF0 = 1; ::[N] step force on the last body\n")
    prev = "0"
    for i in range(1, n + 1):
        node = f"A{i}"
        out.write(f"m{i} > C {node} = m;\n")
        out.write(f"k{i} > L {node}-{prev} = 1/k;\n" if prev != "0" else f"k{i} > L {node} = 1/k;\n")
        out.write(f"b{i} > G {node}-{prev} = b;\n" if prev != "0" else f"b{i} > G {node} = b;\n")
        prev = node
    out.write(f"F > J {prev} = -F0;\n")
    out.write(f"BI > @Int {prev}, x{n}; ::[m] position of the last body\n")
    if "--tr" in sys.argv:
        out.write(f"*TR; TR 0 10;\nPRINT(100) x{n}, {prev};\n")


if __name__ == "__main__":
    main()

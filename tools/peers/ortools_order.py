"""OR-Tools peer of bench-placement: the precedence-constrained open-path TSP, solved to
optimality by CP-SAT.

Reads every DIR/*.order.json (cost matrix with the start as row/column 0, visits 1..n, and
"before" pairs (a, b): visit a before visit b) and solves: an AddCircuit over start + visits
(the arc back to the start costs 0, so the circuit is an open path from the start), position
variables tied to the chosen arcs, pos[a] < pos[b] for every precedence pair, minimising the
cost rounded to micrometres. Writes DIR/ortools_results.json: per instance the CP-SAT status,
its wall time and the visit order (0-based visit indices). The Rust side scores the order on
the unrounded matrix.

Usage: python3 tools/peers/ortools_order.py DIR
"""

import glob
import json
import os
import sys
import time

from ortools.sat.python import cp_model

SCALE = 1e6  # micrometres


def solve(inst):
    n = inst["n"]
    cost = inst["cost_m"]
    m = cp_model.CpModel()
    pos = [m.NewIntVar(0, n, "pos%d" % i) for i in range(n + 1)]
    m.Add(pos[0] == 0)
    arcs, terms = [], []
    for i in range(n + 1):
        for j in range(n + 1):
            if i == j:
                continue
            lit = m.NewBoolVar("x%d_%d" % (i, j))
            arcs.append((i, j, lit))
            if j != 0:
                m.Add(pos[j] == pos[i] + 1).OnlyEnforceIf(lit)
                terms.append(round(cost[i][j] * SCALE) * lit)
    m.AddCircuit(arcs)
    for a, b in inst["before"]:
        m.Add(pos[a + 1] < pos[b + 1])
    m.Minimize(sum(terms))
    s = cp_model.CpSolver()
    s.parameters.max_time_in_seconds = 120.0
    s.parameters.num_workers = 2
    t0 = time.perf_counter()
    st = s.Solve(m)
    ms = (time.perf_counter() - t0) * 1e3
    order = []
    if st in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        order = sorted(range(n), key=lambda v: s.Value(pos[v + 1]))
    return s.StatusName(st), ms, order


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: ortools_order.py DIR (the directory bench-placement wrote)")
    d = sys.argv[1]
    out = []
    for f in sorted(glob.glob(os.path.join(d, "*.order.json"))):
        with open(f) as fh:
            inst = json.load(fh)
        status, ms, order = solve(inst)
        out.append({"name": inst["name"], "status": status, "solve_ms": ms, "order": order})
        print("  ortools %s: %s, %.0f ms" % (inst["name"], status, ms), file=sys.stderr, flush=True)
    with open(os.path.join(d, "ortools_results.json"), "w") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    main()

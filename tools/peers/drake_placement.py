"""Drake peer of bench-placement: the placement program in MathematicalProgram, solved by SNOPT.

Reads every DIR/*.placement.json that bench-placement wrote (a serialised PlacementModel) and
poses the identical nonlinear program:

  variables  v = (x, y, yaw) per relative group
  centre     c_i(v): the object's authored circle centre moved by its chain of planar group
             motions, innermost first: p <- pivot + (x, y) + R(yaw) (p - pivot)
  objective  sum_i |c_i - start_i|^2 + w (|c_i - base| - r_comfort)^2
  subject to |c_a - c_b|^2 >= d^2        every separation (moving-moving and moving-fixed)
             |c_o - c_s|^2 <= r^2        every containment (nested part kept on its support)
             |c_i - base|^2 <= reach^2   reach
             table_min + r_i <= c_i <= table_max - r_i

from the same initial guesses our SCP uses, in the same order ("starts": the Procrustes fit,
the greedy arrangement, the restarts around the base), stopping at the first start from which
the solver reports success. Writes DIR/drake_results.json: per instance the solver and, per
start tried, its status, the Solve() wall time (model construction is timed separately) and
the returned variables. The Rust side scores them with our evaluator.

Usage: python3 tools/peers/drake_placement.py DIR
"""

import glob
import json
import math
import os
import sys
import time
from importlib.metadata import version

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver
from pydrake.symbolic import cos, sin, sqrt


def center(chain, v, p):
    x, y = p
    for k, (px, py) in chain:
        s, c = sin(v[k + 2]), cos(v[k + 2])
        dx, dy = x - px, y - py
        x, y = px + v[k] + c * dx - s * dy, py + v[k + 1] + s * dx + c * dy
    return x, y


def build(model):
    prog = MathematicalProgram()
    n = model["num_variables"]
    v = prog.NewContinuousVariables(n, "v")
    cs = [center(m["chain"], v, m["authored_m"]) for m in model["moving"]]
    bx, by = model["base_m"]
    w, rc = model["comfort_weight"], model["comfort_radius_m"]
    cost = 0
    for m, (cx, cy) in zip(model["moving"], cs):
        sx, sy = m["start_m"]
        r = sqrt((cx - bx) ** 2 + (cy - by) ** 2) - rc
        cost = cost + (cx - sx) ** 2 + (cy - sy) ** 2 + w * r * r
    prog.AddCost(cost)

    def circle(c):
        if "Moving" in c:
            return cs[c["Moving"]]
        return tuple(c["Fixed"])

    for s in model["separations"]:
        ax, ay = circle(s["a"])
        qx, qy = circle(s["b"])
        d = s["distance_m"]
        prog.AddConstraint((ax - qx) ** 2 + (ay - qy) ** 2 >= d * d)
    for k in model.get("containments", []):
        ax, ay = cs[k["object"]]
        qx, qy = circle(k["support"])
        r = k["radius_m"]
        prog.AddConstraint((ax - qx) ** 2 + (ay - qy) ** 2 <= r * r)
    reach = model["reach_max_m"]
    tmin, tmax = model["table_min_m"], model["table_max_m"]
    for m, (cx, cy) in zip(model["moving"], cs):
        prog.AddConstraint((cx - bx) ** 2 + (cy - by) ** 2 <= reach * reach)
        r = m["radius_m"]
        prog.AddConstraint(cx >= tmin[0] + r)
        prog.AddConstraint(cx <= tmax[0] - r)
        prog.AddConstraint(cy >= tmin[1] + r)
        prog.AddConstraint(cy <= tmax[1] - r)
    prog.SetInitialGuess(v, np.array(model["initial"], dtype=float))
    return prog, v


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: drake_placement.py DIR (the directory bench-placement wrote)")
    d = sys.argv[1]
    snopt = SnoptSolver()
    if snopt.available() and snopt.enabled():
        solver, name = snopt, "SNOPT (drake %s)" % version("drake")
    else:
        solver, name = IpoptSolver(), "IPOPT (drake %s)" % version("drake")
    out = []
    files = sorted(glob.glob(os.path.join(d, "*.placement.json")))
    for i, f in enumerate(files):
        with open(f) as fh:
            inst = json.load(fh)
        t0 = time.perf_counter()
        prog, v = build(inst["model"])
        build_ms = (time.perf_counter() - t0) * 1e3
        attempts = []
        for start in inst["starts"]:
            prog.SetInitialGuess(v, np.array(start, dtype=float))
            t1 = time.perf_counter()
            result = solver.Solve(prog)
            t2 = time.perf_counter()
            status = str(result.get_solution_result()).split(".")[-1]
            if name.startswith("SNOPT"):
                status += " (info %d)" % result.get_solver_details().info
            x = result.GetSolution(v)
            vals = [float(a) for a in x] if all(math.isfinite(a) for a in x) else []
            attempts.append({"status": status, "solve_ms": (t2 - t1) * 1e3, "variables": vals})
            print(
                "  drake %d/%d %s start %d: %s, %.0f ms"
                % (i + 1, len(files), inst["name"], len(attempts) - 1, status, (t2 - t1) * 1e3),
                file=sys.stderr,
                flush=True,
            )
            if result.is_success():
                break
        out.append({"name": inst["name"], "solver": name, "build_ms": build_ms, "attempts": attempts})
    with open(os.path.join(d, "drake_results.json"), "w") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    main()

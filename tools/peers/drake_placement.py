"""Drake peer of bench-placement: the placement program in MathematicalProgram, solved by SNOPT,
posed as a Drake user would pose a nonlinear program for speed: one vectorised numpy cost and
one vectorised numpy constraint, each with its analytic gradient (no pydrake.symbolic
expressions, no automatic differentiation of Python code: when Drake asks for gradients it
passes AutoDiffXd, and we return InitializeAutoDiff(value, J @ dx) with our own Jacobian J).

The program (the identical one to ours; bench-placement writes each instance's PlacementModel):

  variables  v = (x, y, yaw) per relative group
  centre     c_i(v): the object's authored circle centre moved by its chain of planar group
             motions, innermost first: p <- pivot + (x, y) + R(yaw) (p - pivot)
  objective  sum_i |c_i - start_i|^2 + w (|c_i - base| - r_comfort)^2
  subject to |c_a - c_b|^2 >= d^2        every separation (moving-moving and moving-fixed)
             |c_o - c_s|^2 <= r^2        every containment (nested part kept on its support)
             |c_i - base|^2 <= reach^2   reach
             table_min + r_i <= c_i <= table_max - r_i

from the same initial guesses our SCP uses, in the same order ("starts"), stopping at the first
start from which SNOPT reports success, with SNOPT's major iterations capped at ours' SCP
iteration cap ("max_iterations"). Each solve reports its wall time, SNOPT's exit code and the
number of function evaluations (calls of the cost) and of those with gradients (AutoDiffXd
calls). SNOPT's major-iteration count is not reachable from pydrake 1.51.1:
SnoptSolverDetails holds only info, xmul, F, Fmul and solve_time, and SNOPT's "Print file"
receives only its banner.

Usage:
  python3 tools/peers/drake_placement.py --serve
      reads one instance path per line on stdin, answers one JSON line per instance on stdout
      (bench-placement alternates ours and this peer instance by instance); the first line
      may be "warmup PATH": solved once, untimed, answered with {"warmup": true}
"""

import json
import math
import sys
import time
from importlib.metadata import version

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions


class Model:
    """The placement model's functions with analytic Jacobians: the centres in plain Python
    floats (chains are a few levels deep), everything over them vectorised in numpy."""

    def __init__(self, m):
        self.n = m["num_variables"]
        self.moving = [([(int(j), float(px), float(py)) for j, (px, py) in mv["chain"]], mv["authored_m"]) for mv in m["moving"]]
        k = len(self.moving)
        self.base = np.array(m["base_m"], dtype=float)
        self.w, self.rc = m["comfort_weight"], m["comfort_radius_m"]
        self.starts = np.array([mv["start_m"] for mv in m["moving"]], dtype=float)
        fixed = []

        def index(ref):
            # a circle: a moving centre (row < k) or a fixed one (row k + f, zero Jacobian)
            if "Moving" in ref:
                return ref["Moving"]
            fixed.append(ref["Fixed"])
            return k + len(fixed) - 1

        seps = m["separations"]
        conts = m.get("containments", [])
        self.sep_a = np.array([index(x["a"]) for x in seps], dtype=int)
        self.sep_b = np.array([index(x["b"]) for x in seps], dtype=int)
        self.cont_a = np.array([x["object"] for x in conts], dtype=int)
        self.cont_b = np.array([index(x["support"]) for x in conts], dtype=int)
        self.fixed = np.array(fixed, dtype=float).reshape(-1, 2)
        self.reach = m["reach_max_m"]
        tmin, tmax = m["table_min_m"], m["table_max_m"]
        r = np.array([mv["radius_m"] for mv in m["moving"]], dtype=float)
        table_lb = np.column_stack([tmin[0] + r, tmin[1] + r]).reshape(-1)
        table_ub = np.column_stack([tmax[0] - r, tmax[1] - r]).reshape(-1)
        self.lb = np.concatenate([[x["distance_m"] ** 2 for x in seps], np.full(len(conts), -np.inf), np.full(k, -np.inf), table_lb])
        self.ub = np.concatenate([np.full(len(seps), np.inf), [x["radius_m"] ** 2 for x in conts], np.full(k, self.reach**2), table_ub])
        self.evaluations = 0
        self.gradients = 0
        self.last = None

    def centres(self, v):
        """C (k x 2) and J (k x 2 x n): every moving centre and its Jacobian (kept for the
        last point: Drake evaluates the cost and the constraints at the same one)."""
        key = v.tobytes()
        if self.last is not None and self.last[0] == key:
            return self.last[1]
        self.last = (key, self._centres(v))
        return self.last[1]

    def _centres(self, v):
        k = len(self.moving)
        C = np.empty((k, 2))
        J = np.zeros((k, 2, self.n))
        for i, (chain, (x, y)) in enumerate(self.moving):
            jac = {}
            for j, px, py in chain:
                c, s = math.cos(v[j + 2]), math.sin(v[j + 2])
                dx, dy = x - px, y - py
                for key, (a, b) in jac.items():
                    jac[key] = (c * a - s * b, s * a + c * b)
                jac[j] = (1.0, 0.0)
                jac[j + 1] = (0.0, 1.0)
                jac[j + 2] = (-s * dx - c * dy, c * dx - s * dy)
                x, y = px + v[j] + c * dx - s * dy, py + v[j + 1] + s * dx + c * dy
            C[i, 0], C[i, 1] = x, y
            for key, (a, b) in jac.items():
                J[i, 0, key], J[i, 1, key] = a, b
        return C, J

    def cost(self, v):
        self.evaluations += 1
        C, J = self.centres(v)
        d = C - self.starts
        e = C - self.base
        r = np.linalg.norm(e, axis=1)
        f = float(np.sum(d * d) + self.w * np.sum((r - self.rc) ** 2))
        g_c = 2.0 * d + (2.0 * self.w * (r - self.rc) / np.maximum(r, 1e-12))[:, None] * e
        return f, np.einsum("ka,kan->n", g_c, J)

    def constraints(self, v):
        C, J = self.centres(v)
        Ce = np.vstack([C, self.fixed])
        Je = np.concatenate([J, np.zeros((len(self.fixed), 2, self.n))])

        def pairs(a, b):
            d = Ce[a] - Ce[b]
            return np.sum(d * d, axis=1), 2.0 * np.einsum("ma,man->mn", d, Je[a] - Je[b])

        sv, sj = pairs(self.sep_a, self.sep_b)
        cv, cj = pairs(self.cont_a, self.cont_b)
        e = C - self.base
        rv, rj = np.sum(e * e, axis=1), 2.0 * np.einsum("ka,kan->kn", e, J)
        vals = np.concatenate([sv, cv, rv, C.reshape(-1)])
        rows = np.vstack([sj.reshape(-1, self.n), cj.reshape(-1, self.n), rj, J.reshape(-1, self.n)])
        return vals, rows


def autodiff(f, scalar, counts=None):
    """A Drake evaluator from f(values) -> (value, Jacobian): floats in, floats out; AutoDiffXd
    in, AutoDiffXd out with the chain rule applied to the analytic Jacobian."""

    def evaluate(x):
        if x.dtype == object:
            xv = ExtractValue(x).reshape(-1)
            dx = ExtractGradient(x)
            val, jac = f(xv)
            if counts is not None:
                counts.gradients += 1
            out = InitializeAutoDiff(np.atleast_1d(val), np.atleast_2d(jac) @ dx).reshape(-1)
            return out[0] if scalar else out
        return f(x)[0]

    return evaluate


def build(model):
    prog = MathematicalProgram()
    v = prog.NewContinuousVariables(model.n, "v")
    prog.AddCost(autodiff(model.cost, True, model), vars=v)
    prog.AddConstraint(autodiff(model.constraints, False), model.lb, model.ub, vars=v)
    return prog, v


def solve(inst, solver):
    m = inst["model"]
    t0 = time.perf_counter()
    model = Model(m)
    prog, v = build(model)
    build_ms = (time.perf_counter() - t0) * 1e3
    attempts = []
    for start in inst["starts"]:
        opts = SolverOptions()
        opts.SetOption(SnoptSolver.id(), "Major iterations limit", int(inst["max_iterations"]))
        model.evaluations = 0
        model.gradients = 0
        t1 = time.perf_counter()
        result = solver.Solve(prog, np.array(start, dtype=float), opts)
        solve_ms = (time.perf_counter() - t1) * 1e3
        x = result.GetSolution(v)
        attempts.append(
            {
                "status": "%s (info %d)" % (str(result.get_solution_result()).split(".")[-1], result.get_solver_details().info),
                "success": bool(result.is_success()),
                "solve_ms": solve_ms,
                "evaluations": model.evaluations,
                "gradient_evaluations": model.gradients,
                "variables": [float(a) for a in x] if all(math.isfinite(a) for a in x) else [],
            }
        )
        if result.is_success():
            break
    return {"name": inst["name"], "solver": "SNOPT (drake %s), numpy evaluators with analytic gradients" % version("drake"), "build_ms": build_ms, "attempts": attempts}


def main():
    if sys.argv[1:] != ["--serve"]:
        sys.exit(__doc__)
    solver = SnoptSolver()
    if not (solver.available() and solver.enabled()):
        sys.exit("this drake has no SNOPT: pip install drake==1.51.1 (bash tools/setup.sh)")
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        warmup = line.startswith("warmup ")
        path = line[len("warmup "):] if warmup else line
        with open(path) as fh:
            inst = json.load(fh)
        out = solve(inst, solver)
        print(json.dumps({"warmup": True} if warmup else out), flush=True)


if __name__ == "__main__":
    main()

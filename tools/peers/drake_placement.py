"""Drake peer of bench-placement: the placement program in MathematicalProgram, solved by SNOPT,
posed as a Drake user would pose a nonlinear program for speed: numpy-vectorised costs and
constraints, each with its analytic Jacobian (no pydrake.symbolic expressions, no automatic
differentiation of Python code: when Drake asks for gradients it passes AutoDiffXd, and we
return InitializeAutoDiff(value, J @ dx) with our own Jacobian J), each constraint bound to the
few variables it depends on and declaring its gradient sparsity pattern, so that SNOPT sees the
sparse Jacobian of the program.

The program (the identical one to ours; bench-placement writes each instance's PlacementModel):

  variables  v = (x, y, yaw) per relative group (the first n = num_variables entries), then
             per separation s a separating line: its direction phi_s and offset b_s, with
             n_s = (cos phi_s, sin phi_s)
  motion     every point of moving object i (its outline, its finger zone, its reference centre
             authored_m) moves rigidly by its chain of planar group motions, innermost first:
             p <- pivot + (x, y) + R(yaw) (p - pivot); c_i = the moved authored_m
  objective  sum_i |c_i - start_i|^2 + w (|c_i - base| - r_comfort)^2
  subject to n_s . p - b_s <= -gap_s / 2   every vertex p of body a of separation s (moved)
             n_s . q - b_s >=  gap_s / 2   every vertex q of body b of separation s (moved, or
                                           fixed in the world: a polygon or the base axis)
             |c_o - c_s|^2 <= r^2          every containment (c_s: a moving centre or fixed)
             |c_i - base|^2 <= reach_i^2   reach
             table_min <= p <= table_max   every moved outline vertex p (not the finger zones),
                                           both coordinates: one row per vertex and coordinate

A line that puts body a at least gap/2 on one side and body b at least gap/2 on the other exists
exactly when the distance between the two convex polygons is at least gap, so this is the same
feasible set as ours (which takes the exact signed distance). The separations are grouped by the
chains of their two bodies (the same placement variables) and bound in chunks of at most CHUNK
separations: each chunk one vectorised evaluator over its chains' placement variables and its
own lines' (phi, b), its gradient sparsity declared.

From the same initial guesses our SCP uses, in the same order ("starts"), stopping at the first
start from which SNOPT reports success, with SNOPT's major iterations capped at ours' SCP
iteration cap ("max_iterations"). Each start's lines are initialised at that start: for every
separation, the best separating direction among the outward edge normals of both polygons (the
separating-axis test; the one with the largest gap, or the least overlap) and b at the middle of
the gap ("init_ms": that initialisation's time, not part of "solve_ms"). Each solve reports its
wall time (SNOPT's Solve() only), SNOPT's exit code and the number of function evaluations
(calls of the cost) and of those with gradients (AutoDiffXd calls); "variables" holds the
placement variables only (the first n). SNOPT's "Superbasics limit" is raised to the number of
variables (the lines of separations that are far from active are free); its other options are
Drake's defaults ("Hessian full memory" and "Scale option" 2 were slower on place-g5-s1, and so
were chunks of 4 or 64 separations). SNOPT's major-iteration count is not in pydrake 1.51.1's
SnoptSolverDetails (info, xmul, F, Fmul, solve_time only); it is in SNOPT's print file when
one is asked for (CommonSolverOption.kPrintFileName: place-g5-s1 took 87 major and 3,076 minor
iterations), which this peer does not write, to keep file output out of the timed solve.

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

# Most separations bound in one evaluator: fewer Python calls against a denser AutoDiffXd
# gradient per call (each carries the chunk's 2 * CHUNK line variables).
CHUNK = 16


def chain_motion(levels, v):
    """The rigid motion of a chain at the placement values v, and what its Jacobian needs.

    levels: [(col, px, py)] innermost first (col: where the level's x, y, yaw sit in v).
    Returns (c, s, tx, ty, jac): world point = R(theta) p + t with (c, s) = (cos, sin) theta,
    and per level (col, cos beta, sin beta, ox, oy): beta the rotation of the levels outside
    it, o the world position of its rotation centre; then d p / d x = (cos beta, sin beta),
    d p / d y = (-sin beta, cos beta), d p / d yaw = perp(p - o)."""
    # Outer composites, outermost first: O_L = identity, O_{k-1} = O_k o level_k.
    beta, ex, ey = 0.0, 0.0, 0.0
    jac = []
    for col, px, py in reversed(levels):
        x, y, th = v[col], v[col + 1], v[col + 2]
        cb, sb = math.cos(beta), math.sin(beta)
        cx, cy = px + x, py + y
        jac.append((col, cb, sb, cb * cx - sb * cy + ex, sb * cx + cb * cy + ey))
        # level_k(p) = R(th) p + d, d = pivot + t - R(th) pivot
        ct, st = math.cos(th), math.sin(th)
        dx, dy = cx - (ct * px - st * py), cy - (st * px + ct * py)
        ex, ey = cb * dx - sb * dy + ex, sb * dx + cb * dy + ey
        beta += th
    return math.cos(beta), math.sin(beta), ex, ey, jac


def moved(local, motion):
    c, s, tx, ty, _ = motion
    return np.column_stack([c * local[:, 0] - s * local[:, 1] + tx, s * local[:, 0] + c * local[:, 1] + ty])


def point_jacobian(J, rows, P, motion, nx, ny):
    """Adds d(n . p)/d(placement) for world points P (rows of J) of a chain's motion."""
    for col, cb, sb, ox, oy in motion[4]:
        J[rows, col] += nx * cb + ny * sb
        J[rows, col + 1] += ny * cb - nx * sb
        J[rows, col + 2] += (P[:, 0] - ox) * ny - (P[:, 1] - oy) * nx


class Chunk:
    """Up to CHUNK separations whose bodies a (and b) move by the same chains: one evaluator
    over those chains' placement variables and the chunk's lines."""

    def __init__(self, model, seps, chain_a, chain_b, body):
        cols = sorted({c for c, _, _ in chain_a} | {c for c, _, _ in chain_b or []})
        self.gcols = [g + j for g in cols for j in range(3)]  # global placement columns
        local = {g: 3 * i for i, g in enumerate(cols)}
        self.P = P = len(self.gcols)
        self.m = m = len(seps)
        self.levels_a = [(local[c], px, py) for c, px, py in chain_a]
        self.levels_b = None if chain_b is None else [(local[c], px, py) for c, px, py in chain_b]
        a_pts, a_sep, b_pts, b_sep = [], [], [], []
        for j, s in enumerate(seps):
            pa, pb = body(s["a"]), body(s["b"])
            a_pts.append(pa)
            a_sep += [j] * len(pa)
            b_pts.append(pb)
            b_sep += [j] * len(pb)
        self.A = np.vstack(a_pts)  # authored (moving) vertices of the bodies a
        self.B = np.vstack(b_pts)  # authored (moving) or world (fixed) vertices of the bodies b
        self.sa, self.sb = np.array(a_sep), np.array(b_sep)
        self.ra, self.rb = len(self.sa), len(self.sb)
        gap = np.array([s["gap_m"] for s in seps])
        self.lb = np.concatenate([np.full(self.ra, -np.inf), gap[self.sb] / 2])
        self.ub = np.concatenate([-gap[self.sa] / 2, np.full(self.rb, np.inf)])
        self.rows_a = np.arange(self.ra)
        self.rows_b = self.ra + np.arange(self.rb)
        self.seps = seps
        # Gradient sparsity: each row touches its chain's columns and its own (phi, b).
        pattern = []
        chain_cols = lambda levels: [c + j for c, _, _ in levels or [] for j in range(3)]
        for r, j in enumerate(self.sa):
            pattern += [(r, c) for c in chain_cols(self.levels_a)] + [(r, P + j), (r, P + m + j)]
        for r, j in enumerate(self.sb):
            rr = self.ra + r
            pattern += [(rr, c) for c in chain_cols(self.levels_b)] + [(rr, P + j), (rr, P + m + j)]
        self.pattern = [(int(a), int(b)) for a, b in pattern]

    def __call__(self, z):
        P, m = self.P, self.m
        phi, off = z[P:P + m], z[P + m:]
        c, s = np.cos(phi), np.sin(phi)
        J = np.zeros((self.ra + self.rb, P + 2 * m))
        ma = chain_motion(self.levels_a, z)
        PA = moved(self.A, ma)
        na_x, na_y = c[self.sa], s[self.sa]
        va = na_x * PA[:, 0] + na_y * PA[:, 1] - off[self.sa]
        point_jacobian(J, self.rows_a, PA, ma, na_x, na_y)
        J[self.rows_a, P + self.sa] = na_x * PA[:, 1] - na_y * PA[:, 0]
        J[self.rows_a, P + m + self.sa] = -1.0
        if self.levels_b is None:
            PB = self.B
        else:
            mb = chain_motion(self.levels_b, z)
            PB = moved(self.B, mb)
        nb_x, nb_y = c[self.sb], s[self.sb]
        vb = nb_x * PB[:, 0] + nb_y * PB[:, 1] - off[self.sb]
        if self.levels_b is not None:
            point_jacobian(J, self.rows_b, PB, mb, nb_x, nb_y)
        J[self.rows_b, P + self.sb] = nb_x * PB[:, 1] - nb_y * PB[:, 0]
        J[self.rows_b, P + m + self.sb] = -1.0
        return np.concatenate([va, vb]), J


class Model:
    """The placement model's functions with analytic Jacobians."""

    def __init__(self, m):
        self.n = n = m["num_variables"]
        self.mv = m["moving"]
        k = len(self.mv)
        self.chains = [[(int(j), float(px), float(py)) for j, (px, py) in mv["chain"]] for mv in self.mv]
        self.keys = [tuple(c for c, _, _ in ch) for ch in self.chains]
        self.authored = np.array([mv["authored_m"] for mv in self.mv], dtype=float).reshape(-1, 2)
        self.starts = np.array([mv["start_m"] for mv in self.mv], dtype=float).reshape(-1, 2)
        self.outline = [np.array(mv["outline_m"], dtype=float).reshape(-1, 2) for mv in self.mv]
        self.zone = [np.array(mv["zone_m"], dtype=float).reshape(-1, 2) for mv in self.mv]
        self.base = np.array(m["base_m"], dtype=float)
        self.w, self.rc = m["comfort_weight"], m["comfort_radius_m"]
        self.reach = np.array([mv["reach_max_m"] for mv in self.mv], dtype=float)
        self.tmin, self.tmax = np.array(m["table_min_m"], dtype=float), np.array(m["table_max_m"], dtype=float)
        self.seps = m["separations"]
        self.conts = m.get("containments", [])
        # Separations grouped by the chains of their bodies, chunked.
        groups = {}
        for si, s in enumerate(self.seps):
            ia = self.owner(s["a"])
            ib = self.owner(s["b"])
            key = (self.keys[ia], None if ib is None else self.keys[ib])
            groups.setdefault(key, []).append(si)
        self.chunks = []  # (Chunk, separation indices)
        for (ka, kb), idx in groups.items():
            ia = self.owner(self.seps[idx[0]]["a"])
            ib = self.owner(self.seps[idx[0]]["b"])
            for i in range(0, len(idx), CHUNK):
                part = idx[i:i + CHUNK]
                ch = Chunk(self, [self.seps[j] for j in part], self.chains[ia], None if ib is None else self.chains[ib], self.body)
                self.chunks.append((ch, part))
        # Per-object rows over the placement variables: containments, reach, table.
        self.table_rows = sum(len(o) for o in self.outline)
        self.evaluations = 0
        self.gradients = 0

    @staticmethod
    def owner(body):
        if "Outline" in body:
            return body["Outline"]
        if "Zone" in body:
            return body["Zone"]
        return None

    def body(self, body):
        """A body's vertices: authored (moving) or world (fixed)."""
        if "Outline" in body:
            return self.outline[body["Outline"]]
        if "Zone" in body:
            return self.zone[body["Zone"]]
        return np.array(body["Fixed"], dtype=float).reshape(-1, 2)

    def motions(self, v):
        """Every moving object's motion at v (one per distinct chain)."""
        cache = {}
        out = []
        for key, ch in zip(self.keys, self.chains):
            if key not in cache:
                cache[key] = chain_motion(ch, v)
            out.append(cache[key])
        return out

    def centres(self, v):
        """C (k x 2) and J (k x 2 x n) of every moving reference centre."""
        mots = self.motions(v)
        k = len(mots)
        C = np.empty((k, 2))
        J = np.zeros((k, 2, self.n))
        for i, mo in enumerate(mots):
            c, s, tx, ty, jac = mo
            ax, ay = self.authored[i]
            x, y = c * ax - s * ay + tx, s * ax + c * ay + ty
            C[i] = x, y
            for col, cb, sb, ox, oy in jac:
                J[i, 0, col] += cb
                J[i, 1, col] += sb
                J[i, 0, col + 1] -= sb
                J[i, 1, col + 1] += cb
                J[i, 0, col + 2] -= y - oy
                J[i, 1, col + 2] += x - ox
        return C, J, mots

    def cost(self, v):
        self.evaluations += 1
        C, J, _ = self.centres(v)
        d = C - self.starts
        e = C - self.base
        r = np.linalg.norm(e, axis=1)
        f = float(np.sum(d * d) + self.w * np.sum((r - self.rc) ** 2))
        g_c = 2.0 * d + (2.0 * self.w * (r - self.rc) / np.maximum(r, 1e-12))[:, None] * e
        return f, np.einsum("ka,kan->n", g_c, J)

    def object_rows(self, v):
        """Containments |c_o - c_s|^2, reach |c_i - base|^2, then per outline vertex its x and y."""
        C, J, mots = self.centres(v)
        vals, rows = [], []
        for ct in self.conts:
            o = ct["object"]
            sup = ct["support"]
            if "Moving" in sup:
                d = C[o] - C[sup["Moving"]]
                dj = J[o] - J[sup["Moving"]]
            else:
                d = C[o] - np.array(sup["Fixed"], dtype=float)
                dj = J[o]
            vals.append(d @ d)
            rows.append(2.0 * d @ dj)
        e = C - self.base
        vals.extend(np.sum(e * e, axis=1))
        rows.extend(2.0 * np.einsum("ka,kan->kn", e, J))
        head_v = np.array(vals, dtype=float)
        head_j = np.array(rows, dtype=float).reshape(-1, self.n)
        tv = np.empty((self.table_rows, 2))
        tj = np.zeros((self.table_rows, 2, self.n))
        r0 = 0
        for i, mo in enumerate(mots):
            Pw = moved(self.outline[i], mo)
            r1 = r0 + len(Pw)
            tv[r0:r1] = Pw
            for col, cb, sb, ox, oy in mo[4]:
                tj[r0:r1, 0, col] += cb
                tj[r0:r1, 1, col] += sb
                tj[r0:r1, 0, col + 1] -= sb
                tj[r0:r1, 1, col + 1] += cb
                tj[r0:r1, 0, col + 2] -= Pw[:, 1] - oy
                tj[r0:r1, 1, col + 2] += Pw[:, 0] - ox
            r0 = r1
        return np.concatenate([head_v, tv.reshape(-1)]), np.vstack([head_j, tj.reshape(-1, self.n)])

    def object_bounds(self):
        nc, k = len(self.conts), len(self.mv)
        lb = np.concatenate([np.full(nc + k, -np.inf), np.tile(self.tmin, self.table_rows)])
        ub = np.concatenate([[ct["radius_m"] ** 2 for ct in self.conts], self.reach ** 2, np.tile(self.tmax, self.table_rows)])
        return lb, ub

    def object_pattern(self):
        """Rows of object_rows and the placement columns each touches."""
        cols = lambda i: [c + j for c in self.keys[i] for j in range(3)]
        pattern = []
        r = 0
        for ct in self.conts:
            cs = set(cols(ct["object"]))
            if "Moving" in ct["support"]:
                cs |= set(cols(ct["support"]["Moving"]))
            pattern += [(r, c) for c in sorted(cs)]
            r += 1
        for i in range(len(self.mv)):
            pattern += [(r, c) for c in cols(i)]
            r += 1
        for i in range(len(self.mv)):
            for _ in range(2 * len(self.outline[i])):
                pattern += [(r, c) for c in cols(i)]
                r += 1
        return pattern

    def lines(self, v):
        """Each separation's line (phi, b) at placement v: the best separating direction among
        the outward edge normals of both (moved) polygons, b at the middle of the gap; in the
        order of the program's line variables (chunk by chunk)."""
        mots = self.motions(v)
        phis, offs = [], []
        for ch, part in self.chunks:
            for si in part:
                s = self.seps[si]
                pa = self.world(s["a"], mots)
                pb = self.world(s["b"], mots)
                nrm = np.vstack([edge_normals(pa), -edge_normals(pb)])
                # gap along n (from a to b): min n.q - max n.p
                gaps = np.min(nrm @ pb.T, axis=1) - np.max(nrm @ pa.T, axis=1)
                j = int(np.argmax(gaps))
                n_ = nrm[j]
                phis.append(math.atan2(n_[1], n_[0]))
                offs.append(0.5 * (np.min(pb @ n_) + np.max(pa @ n_)))
        return phis, offs

    def world(self, body, mots):
        if "Fixed" in body:
            return self.body(body)
        i = self.owner(body)
        return moved(self.body(body), mots[i])


def edge_normals(poly):
    """Outward unit edge normals of a counter-clockwise polygon (none for a point)."""
    if len(poly) < 3:
        return np.zeros((0, 2))
    e = np.roll(poly, -1, axis=0) - poly
    ln = np.linalg.norm(e, axis=1)
    keep = ln > 1e-15
    return np.column_stack([e[keep, 1], -e[keep, 0]]) / ln[keep, None]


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
            jac = np.atleast_2d(jac)
            # Drake's solvers pass the identity (the binding's own variables): skip J @ I.
            if not (dx.shape == (jac.shape[1], jac.shape[1]) and np.array_equal(dx, np.eye(dx.shape[0]))):
                jac = jac @ dx
            out = InitializeAutoDiff(np.atleast_1d(val), jac).reshape(-1)
            return out[0] if scalar else out
        return f(x)[0]

    return evaluate


def build(model):
    prog = MathematicalProgram()
    v = prog.NewContinuousVariables(model.n, "v")
    ns = sum(len(part) for _, part in model.chunks)
    phi = prog.NewContinuousVariables(ns, "phi")
    off = prog.NewContinuousVariables(ns, "b")
    prog.AddCost(autodiff(model.cost, True, model), vars=v)
    lb, ub = model.object_bounds()
    b = prog.AddConstraint(autodiff(model.object_rows, False), lb, ub, vars=v)
    b.evaluator().SetGradientSparsityPattern(model.object_pattern())
    k = 0
    for ch, part in model.chunks:
        z = np.concatenate([v[ch.gcols], phi[k:k + len(part)], off[k:k + len(part)]])
        b = prog.AddConstraint(autodiff(ch, False), ch.lb, ch.ub, vars=z)
        b.evaluator().SetGradientSparsityPattern(ch.pattern)
        k += len(part)
    return prog, v, phi, off


def solve(inst, solver):
    m = inst["model"]
    t0 = time.perf_counter()
    model = Model(m)
    prog, v, phi, off = build(model)
    build_ms = (time.perf_counter() - t0) * 1e3
    attempts = []
    for start in inst["starts"]:
        opts = SolverOptions()
        opts.SetOption(SnoptSolver.id(), "Major iterations limit", int(inst["max_iterations"]))
        opts.SetOption(SnoptSolver.id(), "Superbasics limit", int(prog.num_vars()))
        model.evaluations = 0
        model.gradients = 0
        t1 = time.perf_counter()
        x0 = np.array(start, dtype=float)
        phis, offs = model.lines(x0)
        init_ms = (time.perf_counter() - t1) * 1e3
        guess = np.concatenate([x0, phis, offs])
        t1 = time.perf_counter()
        result = solver.Solve(prog, guess, opts)
        solve_ms = (time.perf_counter() - t1) * 1e3
        x = result.GetSolution(v)
        attempts.append(
            {
                "status": "%s (info %d)" % (str(result.get_solution_result()).split(".")[-1], result.get_solver_details().info),
                "success": bool(result.is_success()),
                "solve_ms": solve_ms,
                "init_ms": init_ms,
                "evaluations": model.evaluations,
                "gradient_evaluations": model.gradients,
                "variables": [float(a) for a in x] if all(math.isfinite(a) for a in x) else [],
            }
        )
        if result.is_success():
            break
    return {
        "name": inst["name"],
        "solver": "SNOPT (drake %s), numpy evaluators with analytic gradients, separating lines" % version("drake"),
        "build_ms": build_ms,
        "separations": len(model.seps),
        "rows": int(sum(ch.ra + ch.rb for ch, _ in model.chunks) + len(model.conts) + len(model.mv) + 2 * model.table_rows),
        "decision_variables": int(prog.num_vars()),
        "attempts": attempts,
    }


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

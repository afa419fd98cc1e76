"""Independent UR5 forward kinematics for the planner's cross-check test.

Reads JSON {"robot_toml": PATH, "q": [[6 floats], ...]} on stdin and writes JSON
{"flange": [[16 floats row-major], ...], "notes": [...]} on stdout, computed by
roboticstoolbox-python's DH model `rtb.models.DH.UR5()`.

rtb's UR5 uses d1 = 0.089459 m (the later UR value) where our description uses the published
0.089159 m; the script checks that every other DH parameter agrees with the TOML and sets d1 from
the TOML, so the comparison tests the FK engine on identical parameters.
Needs: pip install roboticstoolbox-python (exit code 3 with a message if missing).
"""

import json
import sys
import tomllib

try:
    import numpy as np
    import roboticstoolbox as rtb
except ImportError as e:  # pragma: no cover
    print(f"missing Python package: {e}; run the setup script (pip install roboticstoolbox-python)",
          file=sys.stderr)
    sys.exit(3)


def main() -> None:
    req = json.load(sys.stdin)
    with open(req["robot_toml"], "rb") as f:
        desc = tomllib.load(f)
    robot = rtb.models.DH.UR5()
    notes = []
    for i, (link, j) in enumerate(zip(robot.links, desc["joints"])):
        for ours, theirs, what in ((j["a_m"], link.a, "a"), (j["alpha_rad"], link.alpha, "alpha"),
                                   (j["d_m"], link.d, "d")):
            if abs(ours - theirs) > 1e-12:
                if i == 0 and what == "d":
                    notes.append(f"rtb UR5 d1 = {theirs}, ours = {ours}: using ours")
                    link.d = ours
                else:
                    print(f"DH mismatch joint {i + 1} {what}: ours {ours}, rtb {theirs}",
                          file=sys.stderr)
                    sys.exit(4)
        link.offset = j["theta_offset_rad"]
    out = [robot.fkine(np.array(q, dtype=float)).A.reshape(-1).tolist() for q in req["q"]]
    json.dump({"flange": out, "notes": notes}, sys.stdout)


if __name__ == "__main__":
    main()

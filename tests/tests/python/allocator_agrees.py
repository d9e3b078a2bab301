"""The example Python force allocator against the Rust one (`dexpipe-tool allocate`, path in
argv[1]) on the same problems: the same status, and forces within 1e-6 N. Exits 1 on the
first disagreement. Run by tests/tests/python.rs."""

import json
import math
import pathlib
import subprocess
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "tools/python/examples"))
import force_allocator  # noqa: E402

TOLERANCE_N = 1e-6

# The default run's three contacts on the thesis ellipse (a = 0.02 m, b = 0.06 m), object
# frame, inward normals.
ELLIPSE = [((0.02, 0.0), (-1.0, 0.0)), ((-0.01, 0.05196), (0.25, -0.866)),
           ((-0.01, -0.05196), (0.25, 0.866))]


def problems():
    weight_n = 0.1 * 9.81
    for angle_deg in (0.0, 20.0, 90.0, 135.0):
        a = math.radians(angle_deg)
        # Gravity in the object frame of an object turned by `a`.
        yield ELLIPSE, 0.3, 8, [-weight_n * math.sin(a), -weight_n * math.cos(a), 0, 0, 0, 0]
    yield ELLIPSE, 0.5, 16, [0.3, -0.981, 0.0, 0.0, 0.0, 0.004]
    # Every contact pushes the same way: nothing balances the normal forces, infeasible.
    one_side = [((-0.02, y), (1.0, 0.0)) for y in (-0.01, 0.0, 0.01)]
    yield one_side, 0.3, 8, [0.0, -0.981, 0.0, 0.0, 0.0, 0.0]


def main():
    tool = sys.argv[1]
    for contacts, mu, faces, wrench in problems():
        problem = {"contacts": [{"position_m": list(p), "normal": list(n)} for p, n in contacts],
                   "mu": mu, "faces": faces, "wrench": wrench}
        out = subprocess.run([tool, "allocate"], input=json.dumps(problem), text=True,
                             capture_output=True, check=True)
        rust = json.loads(out.stdout)
        status, forces, _ = force_allocator.allocate(
            [(p[0], p[1], 0.0) for p, _ in contacts], [(n[0], n[1], 0.0) for _, n in contacts],
            mu, faces, np.array(wrench, dtype=float), "numpy")
        python_status = status.name.lower()
        if python_status != rust["status"].replace(" ", "_").lower():
            print(f"{problem}: python {python_status}, rust {rust['status']}")
            return 1
        if forces is not None:
            difference = np.max(np.abs(np.array(rust["forces"]) - forces))
            if not difference <= TOLERANCE_N:
                print(f"{problem}: forces differ by {difference} N:\n"
                      f"python {forces.tolist()}\nrust {rust['forces']}")
                return 1
        print(f"mu {mu} faces {faces} wrench {wrench}: {python_status}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Writes the shipped reference scenes in keyframes/ from shared/reference/test-folds.md.

Run once by hand (`python tools/make_reference_scenes.py`); the YAML files are what ships, and
tests check their keyframes close (zero gap) with the package's own forward kinematics.
"""
import math
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "keyframes"
T = (math.sqrt(2) - 1) / 2
NAMES = "c1 c2 c3 c4 C M1 M2 M3 M4 K1 K2 K3 K4".split()
XY = [(0, 0), (1, 0), (1, 1), (0, 1), (.5, .5), (.5, 0), (1, .5), (.5, 1), (0, .5), (.5, T), (1 - T, .5), (.5, 1 - T), (T, .5)]
V = {n: i for i, n in enumerate(NAMES)}
MIRROR = dict(c1="c3", c2="c4", c3="c1", c4="c2", C="C", M1="M3", M2="M4", M3="M1", M4="M2", K1="K3", K2="K4", K3="K1", K4="K2")
FRONT = [("c1", "M1", "K1"), ("c1", "K1", "K4"), ("c1", "K4", "M4"), ("K1", "C", "K4"),
         ("M1", "c2", "K1"), ("K1", "c2", "C"), ("c2", "K2", "C"), ("c2", "M2", "K2")]
FACES = FRONT + [tuple(MIRROR[v] for v in f) for f in FRONT]
RHO_K = -2 * math.degrees(math.atan(math.sin(math.pi / 8)))


def key(a, b):
    i, j = sorted((V[a], V[b]))
    return f"{i}-{j}"


def petal_angles(state):
    angles = {}
    for k in ("K1", "K2", "K3", "K4"):
        angles[key("C", k)] = -180
    angles[key("K1", "M1")] = angles[key("K4", "M4")] = [-180, -90, 0][state]
    angles[key("K2", "M2")] = angles[key("K3", "M3")] = -180
    angles[key("C", "c2")] = angles[key("C", "c4")] = 180
    angles[key("K1", "K4")] = [0, 90, 180][state]
    for a, b in (("c1", "K1"), ("c1", "K4"), ("c2", "K1"), ("c4", "K4")):
        angles[key(a, b)] = [0, RHO_K, -180][state]
    return angles


def fmt_num(x):
    return repr(float(x)) if x != int(x) else str(int(x))


def petal_lines(header, interpolation, correction):
    assignments = {k: ("V" if v > 0 else "M") for k, v in {**petal_angles(2), **petal_angles(1)}.items() if v != 0}
    assignments[key("K1", "M1")] = assignments[key("K4", "M4")] = "M"
    lines = header + [
        "# Geometry: shared/reference/test-folds.md. Vertices: " + ", ".join(f"{i} {n}" for i, n in enumerate(NAMES)),
        "origami-anim: 1",
        "name: Petal fold",
        "pattern:",
        "  vertices: [" + ", ".join(f"[{fmt_num(x)}, {fmt_num(y)}]" for x, y in XY) + "]",
        "  faces: [" + ", ".join("[" + ", ".join(str(V[v]) for v in f) + "]" for f in FACES) + "]",
        "  assignments: {" + ", ".join(f'"{k}": {v}' for k, v in sorted(assignments.items())) + "}",
        "animation:",
        "  inbetweens: 60",
        "  fps: 30",
        f"  interpolation: {interpolation}",
        "correction:",
        *[f"  {k}: {v}" for k, v in correction],
        "effects: []",
        "keyframes:",
    ]
    for name, state in (("preliminary base", 0), ("flap half lifted", 1), ("petal folded", 2)):
        angles = ", ".join(f'"{k}": {fmt_num(v)}' for k, v in sorted(petal_angles(state).items()) if not (state == 0 and v == 0))
        lines += [f"  - name: {name}", f"    root: {FACES.index(('K1', 'C', 'K4'))}", f"    fold_angles: {{{angles}}}"]
    return lines


def write_petal():
    header = [
        "# The paper's experiment (Furuta, Mitani, Fukui, sec. 4): a Petal fold on a preliminary base.",
        "# Three keyframes: the preliminary base, the front flap half lifted, the petal folded flat.",
        "# Interpolated the paper's way (centroids and quaternions linearly) and corrected frame to frame",
        "# (carry) by the kinematic solver: the spring-hinge model's energy minimised over the fold",
        "# angles, which closes the gaps to rounding and never lets a crease fold through itself.",
        "# petal_fold_paper.yaml is the same fold with the paper's own explicit dynamics.",
    ]
    correction = [("model", "spring-hinge"), ("solver", "kinematic"), ("iterations", 10), ("carry", "true")]
    (OUT / "petal_fold.yaml").write_text("\n".join(petal_lines(header, "linear", correction)) + "\n")
    header = [
        "# The Petal fold exactly as the paper animates it (Furuta, Mitani, Fukui, sec. 4): linear",
        "# interpolation, 10 iterations of explicit spring-hinge dynamics per frame at k = 1, D = 1,",
        "# dt = 0.01, rotation share 0.7, each frame starting from the corrected previous one.",
        "# dt 0.01 is above this pattern's explicit-Euler bound (its smallest faces weigh 0.043), so the",
        "# solver splits each step in two (stability: substep); `refuse` would stop with the bound instead.",
    ]
    correction = [("model", "spring-hinge"), ("solver", "explicit"), ("iterations", 10), ("stiffness", 1.0),
                  ("damping", 1.0), ("dt", 0.01), ("rotation_share", 0.7), ("carry", "true"), ("stability", "substep")]
    (OUT / "petal_fold_paper.yaml").write_text("\n".join(petal_lines(header, "linear", correction)) + "\n")


if __name__ == "__main__":
    write_petal()

"""Derive everything and write ``generated/`` (run: ``python -m derivation.generate OUTDIR``).

Output is deterministic: same bytes on every run and under any PYTHONHASHSEED.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .closed_form import CIRCLE_SWITCH, verify_determinant
from .codegen import cse_function, numpy_module
from .functions import specs
from .reduction import verify_eq8_identity, verify_paper_forms

MODULE_DOC = """\
Numpy kinematics of the hydraulic shoulder, generated from the SymPy derivation.

Every function broadcasts its scalar arguments over leading axes and returns float64
arrays shaped (...) + (trailing shape). Conventions: theta = (theta_x, theta_y, theta_z)
in rad with S = Rz(theta_z) Ry(theta_y) Rx(theta_x); rho = (rho_1..rho_4) in m, legs 1 and
2 end at P1, legs 3 and 4 at P2; coefficients A-G in m^2.
"""

CONSTANTS = {
    "CIRCLE_SWITCH": (CIRCLE_SWITCH, "|sin_angle| below which fk_closed uses its circle branch"),
    # Runtime defaults shared by shoulder_sym (imported from here) and the C header.
    "DEFAULT_SIGMA": (1e-5, "default leg-length noise level sigma (m): LVDT resolution, 10 um"),
    "DEFAULT_FACTOR": (6.0, "|redundancy| > FACTOR * sigma is INCONSISTENT; the redundancy "
                            "residual is N(0, sigma^2), so 6 gives a 2e-9 false-alarm rate"),
    "DEFAULT_HALF_RANGE": (math.pi / 6, "default workspace |theta_i| <= pi/6 (rad), the paper's"),
    "WORKSPACE_TOL": (1e-9, "tolerance (rad) on the workspace bound (boundary poses pass)"),
    # Three-leg FK (forward.three_legs and the C shoulder_fk_three).
    "THREE_MAX_ITER": (30, "three-leg FK: at most this many Newton steps"),
    "THREE_STEP_TOL": (1e-13, "three-leg FK: converged when every angle moved less (rad)"),
    "THREE_SHARE_MIN": (0.05, "three-leg FK: |share| (det J3 / sqrt(det J^T J)) below which "
                              "the three-leg set is singular"),
    "THREE_PATH_POINTS": (9, "three-leg FK: points (ends included) on theta0 -> theta where "
                             "the branch is checked"),
    "THREE_MAX_JUMP": (0.1, "three-leg FK: a solution further than this (rad) from theta0 is "
                            "WRONG_BRANCH"),
    # General leg model FK (shoulder_sym.legshoulder and src/c/legmodel.c), issue 13.
    "LEGMODEL_MAX_ITER": (30, "general-model FK: at most this many Gauss-Newton steps"),
    "LEGMODEL_STEP_TOL": (1e-13, "general-model FK: converged when every angle moved less (rad)"),
    "LEGMODEL_RCOND_MIN": (1e-8, "general-model FK: J^T J with a smaller reciprocal condition "
                                 "number at the solution is SINGULAR"),
}


def build() -> dict[str, str]:
    verify_eq8_identity()
    verify_paper_forms()
    verify_determinant()
    results = [cse_function(s) for s in specs()]
    files = {"kinematics.py": numpy_module(results, MODULE_DOC, CONSTANTS)}
    files["__init__.py"] = (
        '"""Generated code (numpy, C99) and EQUATIONS.md; see derivation/. Do not edit."""\n'
    )
    from .equations_doc import equations_markdown

    files["EQUATIONS.md"] = equations_markdown()
    try:
        from .c_emit import c_files
    except ImportError:  # pragma: no cover - C generation lands with the C issue
        pass
    else:
        files.update(c_files(results))
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("outdir", type=Path)
    args = ap.parse_args(argv)
    args.outdir.mkdir(parents=True, exist_ok=True)
    for name, text in sorted(build().items()):
        (args.outdir / name).write_text(text, encoding="utf-8", newline="\n")
        print(f"wrote {args.outdir / name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

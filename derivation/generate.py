"""Derive everything and write ``generated/`` (run: ``python -m derivation.generate OUTDIR``).

Output is deterministic: same bytes on every run and under any PYTHONHASHSEED.
"""

from __future__ import annotations

import argparse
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

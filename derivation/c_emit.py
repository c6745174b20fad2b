"""C99 emitter: ``shoulder_kinematics.h`` and ``shoulder_kinematics.c`` (see generate.py).

The ``shoulder_gen_*`` functions print the SAME :class:`CseResult` as the numpy module
(:func:`codegen.c_function_body`), so C and numpy perform the same operations in the same
order; compiled with ``-ffp-contract=off`` they agree bit for bit except where the maths
libraries differ (numpy's SIMD ``arctan2``: 1 ulp).  The public API (``shoulder_fk`` and
friends) wraps them with the status checks of ``Shoulder.fk(method="closed")`` and a
three-leg Newton solve.  Status codes come from ``src/shoulder_sym/status.py`` and the
defaults from ``generate.CONSTANTS``, so neither is typed twice.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

import sympy as sp

from .codegen import (
    HEADER_LINES,
    CCodePrinter,
    CseResult,
    _constant_symbols,
    _specialise,
    _split_condition,
    c_function_body,
)

PREFIX = "shoulder_gen_"
HEADER = "shoulder_kinematics.h"
SOURCE = "shoulder_kinematics.c"

# Input groups of a FunctionSpec -> (C parameter, its name, how to read symbol k).
_INPUTS = {
    "coefficients": ("const shoulder_coefficients *c", "c", lambda s, k: f"c->{s}"),
    "geometry": ("const double geometry[5]", "geometry", lambda s, k: f"geometry[{k}]"),
    "theta": ("const double theta[3]", "theta", lambda s, k: f"theta[{k}]"),
    "rho": ("const double rho[4]", "rho", lambda s, k: f"rho[{k}]"),
    "legmodel": ("const double model[28]", "model", lambda s, k: f"model[{k}]"),
}


def _status_enum():
    """(name, value, reason) of every Status, read from the runtime's status.py."""
    path = Path(__file__).resolve().parents[1] / "src" / "shoulder_sym" / "status.py"
    spec = importlib.util.spec_from_file_location("_shoulder_status_for_codegen", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclass/enum machinery looks the module up
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules[spec.name]
    return [(s.name, int(s.value), mod._REASONS[s]) for s in mod.Status]


def _size(shape) -> int:
    n = 1
    for s in shape:
        n *= s
    return n


def _signature(res: CseResult) -> str:
    spec = res.spec
    params = []
    for group, _, _ in spec.inputs:
        if group not in _INPUTS:
            raise ValueError(f"{spec.name}: input group {group!r} has no C form")
        params.append(_INPUTS[group][0])
    groups = {g for g, _, _ in spec.inputs}
    for out in spec.outputs:
        if out.name in groups or out.name == "c":
            raise ValueError(f"{spec.name}: output {out.name!r} clashes with an input")
        params.append(f"double *{out.name}" if not out.shape
                      else f"double {out.name}[{_size(out.shape)}]")
    return f"void {PREFIX}{spec.name}({', '.join(params)})"


def _doc_comment(res: CseResult) -> list[str]:
    spec = res.spec
    lines = ["/* " + spec.doc.strip().replace("\n", "\n * ")]
    for group, syms, doc in spec.inputs:
        lines.append(f" *   in  {group}: {', '.join(str(s) for s in syms)}: {doc}")
    for out in spec.outputs:
        shape = "" if not out.shape else " [" + "x".join(map(str, out.shape)) + ", row-major]"
        lines.append(f" *   out {out.name}{shape}: {out.doc}")
    lines.append(" */")
    return lines


def _read_inputs(spec, exprs) -> list[str]:
    """``const double`` copies of the input symbols that ``exprs`` use."""
    used = set()
    for expr in exprs:
        used |= {str(s) for s in sp.sympify(expr).free_symbols}
    body = []
    for group, syms, _ in spec.inputs:
        _, param, read = _INPUTS[group]
        names = [str(s) for s in syms]
        if not any(n in used for n in names):
            body.append(f"    (void){param};")
        for k, n in enumerate(names):
            if n in used:
                body.append(f"    const double {n} = {read(n, k)};")
    return body


def _body(res: CseResult, extra=None) -> list[str]:
    """Inputs, numbered const temporaries, outputs; ``return extra;`` if given."""
    spec = res.spec
    exprs = [e for _, e in res.replacements] + list(res.outputs)
    if extra is not None:
        exprs.append(extra)
    out_names = {o.name: (f"*{o.name}" if not o.shape else o.name) for o in spec.outputs}
    body = _read_inputs(spec, exprs) + c_function_body(res, out_names)
    if extra is not None:
        pr = CCodePrinter(_constant_symbols(spec, res.replacements))
        body.append(f"    return {pr.doprint(extra)};")
    return body


def _function(res: CseResult) -> str:
    """The C function of ``res``, split like the numpy one (see codegen._split_condition):
    the 'if' specialisation on every call, the 'else' one where its condition fails."""
    spec = res.spec
    head = _doc_comment(res) + [_signature(res)]
    cond = _split_condition(res)
    if cond is None:
        return "\n".join(head + ["{", *_body(res), "}"]) + "\n"
    n = len(res.outputs)
    repl_t, outs_t = _specialise(res, cond, True)
    repl_f, outs_f = _specialise(res, cond, False)
    if len(outs_t) != n + 1 or len(outs_f) != n:
        raise ValueError(f"{spec.name}: unexpected specialisation of {cond}")
    sig = _signature(res)
    params = sig[sig.index("(") + 1:-1]
    args = [_INPUTS[g][1] for g, _, _ in spec.inputs] + [o.name for o in spec.outputs]
    name_if, name_else = f"{spec.name}_if", f"{spec.name}_else"
    return "\n".join([
        f"/* {spec.name} where its branch condition holds; returns the condition. */",
        f"static int {name_if}({params})", "{",
        *_body(CseResult(spec=spec, replacements=repl_t, outputs=outs_t[:n]), outs_t[n]), "}",
        "",
        f"/* {spec.name} where its branch condition fails. */",
        f"static void {name_else}({params})", "{",
        *_body(CseResult(spec=spec, replacements=repl_f, outputs=outs_f)), "}",
        "",
        *head, "{",
        f"    if (!{name_if}({', '.join(args)})) {{",
        f"        {name_else}({', '.join(args)});",
        "    }", "}",
    ]) + "\n"


def _comment_block(lines) -> str:
    return "/*\n" + "".join(f" * {ln}".rstrip() + "\n" for ln in lines) + " */\n"


def _c_value(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"constant {value!r} has no C form")
    return repr(value)  # shortest round-trip repr: the C compiler reads the same double


def header(results: list, constants: dict, source_sha256: str) -> str:
    c_results = [r for r in results if r.spec.c]
    parts = [_comment_block([*HEADER_LINES, "", *_HEADER_DOC.strip("\n").split("\n")])]
    parts.append("#ifndef SHOULDER_KINEMATICS_H\n#define SHOULDER_KINEMATICS_H\n\n"
                 "#include <stddef.h>\n\n#ifdef __cplusplus\nextern \"C\" {\n#endif\n")
    parts.append("/* Constants (the same values as shoulder_sym.generated.kinematics). */")
    for name, (value, doc) in constants.items():
        parts.append(f"/* {doc} */\n#define SHOULDER_{name} {_c_value(value)}")
    parts.append("")
    parts.append("/* Eq 8 coefficients (m^2); the kinematics depends on these only. */\n"
                 "typedef struct { double A, B, C, D, E, F, G; } shoulder_coefficients;\n")
    enum = ["/* Per-sample status, the same codes and meanings as shoulder_sym.Status.",
            " * When several apply, the first in this order is reported. */",
            "typedef enum {"]
    statuses = _status_enum()
    for k, (name, value, reason) in enumerate(statuses):
        comma = "," if k + 1 < len(statuses) else ""
        enum.append(f"    SHOULDER_{name} = {value}{comma} /* {reason} */")
    enum.append("} shoulder_status;\n")
    parts.append("\n".join(enum))
    parts.append("/* SHA-256 of shoulder_kinematics.c as generated: lets a binding detect a stale "
                 "build. */\n"
                 f'#define SHOULDER_SOURCE_SHA256 "{source_sha256}"\n')
    parts.append("/* Returned by shoulder_fk_three for excluded_leg outside 0..3 (no status). */\n"
                 "#define SHOULDER_INVALID_ARGUMENT (-1)\n")
    parts.append(_API_DECLARATIONS.strip("\n") + "\n")
    parts.append("/* ---- Generated functions (one sympy.cse each, shared with numpy) ---- */\n")
    for r in c_results:
        parts.append("\n".join(_doc_comment(r)) + "\n" + _signature(r) + ";\n")
    parts.append("#ifdef __cplusplus\n}\n#endif\n\n#endif /* SHOULDER_KINEMATICS_H */")
    return "\n".join(parts).rstrip("\n") + "\n"


def source(results: list) -> str:
    c_results = [r for r in results if r.spec.c]
    parts = [_comment_block([*HEADER_LINES, "", "C99; see shoulder_kinematics.h for the API. "
                             "Compile with -ffp-contract=off to",
                             "match the numpy module operation for operation."])]
    parts.append(f'#include "{HEADER}"\n\n#include <math.h>\n')
    parts.append("/* ---- Generated functions ---- */\n")
    for r in c_results:
        parts.append(_function(r))
    parts.append("/* ---- API (fixed text in derivation/c_emit.py) ---- */\n")
    parts.append(_API_SOURCE.strip("\n") + "\n")
    return "\n".join(parts).rstrip("\n") + "\n"


def c_files(results: list) -> dict[str, str]:
    """The generated C header and source, keyed by file name."""
    from .generate import CONSTANTS

    src = source(results)
    digest = hashlib.sha256(src.encode("utf-8")).hexdigest()
    return {HEADER: header(results, CONSTANTS, digest), SOURCE: src}


_HEADER_DOC = """
Kinematics of the actuator-redundant hydraulic shoulder (a 3-DOF spherical parallel
manipulator with four legs) in dependency-free C99: <math.h> and <stddef.h> only, no
allocation, no global state, re-entrant (every function may run in any thread at once).

Units and conventions
  theta[3]  ZYX angles (theta_x, theta_y, theta_z) in rad, S = Rz(theta_z) Ry(theta_y) Rx(theta_x).
  rho[4]    leg lengths (rho_1, rho_2, rho_3, rho_4) in m; array index k is leg k + 1;
            legs 1 and 2 end at P1, legs 3 and 4 at P2.
  shoulder_coefficients  the eq 8 coefficients A..G in m^2 (paper: A = 0.0268, B = 0.0045,
            C = 0.0083, D = 0.0026, E = 0.0048, F = 0.0092, G = 0.0169).
  Jacobians are row-major: ik  jac[3*i + j] = d rho_(i+1) / d theta_j (4x3, m/rad),
                           fk  jac[4*j + i] = d theta_j / d rho_(i+1) (3x4, rad/m),
            with i = 0..3 the leg index and j = 0, 1, 2 for theta_x, theta_y, theta_z.
  Batches are n consecutive samples: rho n x 4, theta n x 3, jac n x 12, row-major.

Forward kinematics is the exact closed form from all four legs (Shoulder.fk(method="closed")
in Python, same statuses).  On any status other than SHOULDER_OK theta is NaN; NaN, infinite,
zero or negative leg lengths never yield a finite pose.  Pointers must be non-NULL unless
documented "or NULL"; c must point to positive finite coefficients.

Build: cc -std=c99 -O2 -ffp-contract=off -c shoulder_kinematics.c; link with -lm.
"""

_API_DECLARATIONS = """
/* ---- API ---- */

/* Inverse kinematics, eq 8: leg lengths rho[4] (m) of the pose theta[3] (rad). */
void shoulder_ik(const shoulder_coefficients *c, const double theta[3], double rho[4]);

/* Leg Jacobian d rho / d theta at theta[3]: jac[12], 4x3 row-major (m/rad). */
void shoulder_ik_jacobian(const shoulder_coefficients *c, const double theta[3], double jac[12]);

/* Closed-form forward kinematics with the default checks (sigma SHOULDER_DEFAULT_SIGMA,
 * factor SHOULDER_DEFAULT_FACTOR, workspace SHOULDER_DEFAULT_HALF_RANGE).
 * Returns a shoulder_status; theta[3] (rad) is NaN unless SHOULDER_OK.  residual (or NULL)
 * receives the RMS of rho - ik(theta) over the legs (m), NaN for non-finite/non-positive input. */
int shoulder_fk(const shoulder_coefficients *c, const double rho[4], double theta[3],
                double *residual);

/* shoulder_fk with explicit checks, in this order (the first that applies is returned):
 *   SHOULDER_NON_FINITE       a rho is NaN or infinite;
 *   SHOULDER_NON_POSITIVE     a rho is <= 0;
 *   SHOULDER_UNREACHABLE      no real rotation (reach <= 0, circle_disc < 0, theta not finite);
 *   SHOULDER_SINGULAR         circle_margin < 2 * factor * sigma (two poses fit the noise);
 *   SHOULDER_INCONSISTENT     |redundancy| > factor * sigma (legs disagree; a faulty sensor);
 *   SHOULDER_OUT_OF_WORKSPACE |theta_i| > half_range + SHOULDER_WORKSPACE_TOL.
 * sigma: leg noise level (m, > 0); factor (> 0); half_range (rad, > 0).
 * residual, redundancy (m, each or NULL): as computed, NaN for non-finite/non-positive input. */
int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy);

/* Jacobian d theta / d rho of the closed-form map (same branch rule): jac[12], 3x4 row-major
 * (rad/m).  Returns SHOULDER_NON_FINITE / SHOULDER_NON_POSITIVE for bad input and
 * SHOULDER_UNREACHABLE where the map is undefined (a non-finite entry); jac is NaN then. */
int shoulder_fk_jacobian(const shoulder_coefficients *c, const double rho[4], double jac[12]);

/* shoulder_fk over n samples: rho n x 4, theta n x 3, residual n (or NULL), status n (or NULL).
 * Returns the number of samples whose status is not SHOULDER_OK. */
size_t shoulder_fk_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                         double *theta, double *residual, int *status);

/* shoulder_fk_ex over n samples; residual, redundancy (n), raw_theta (n x 3: the closed form's
 * angles before the checks, NaN for non-finite/non-positive input; for studies of failure,
 * never for control) and status (n) may each be NULL.  Returns the count of non-OK samples. */
size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status);

/* Forward kinematics from the three legs other than excluded_leg (0..3; array index, leg
 * excluded_leg + 1) for when one sensor is known bad; the twin of Python's
 * Shoulder.fk(rho, legs=...) (forward.three_legs).  Newton on the three leg residuals from
 * theta0[3] (rad): theta <- theta + J3^-1 (rho3 - ik3(theta)), J3 the 4x3 ik Jacobian
 * without row excluded_leg, at most SHOULDER_THREE_MAX_ITER steps, converged when every
 * |step| < SHOULDER_THREE_STEP_TOL.  share(theta) = det J3 / sqrt(sum of the squared
 * determinants of the four three-leg sets) (= det J3 / sqrt(det J^T J), in [-1, 1]; three
 * legs alone are singular where it is 0, inside the workspace).  Returns, first that applies:
 *   SHOULDER_NON_FINITE       a rho (all four are checked, as in Python) or theta0 is not
 *                             finite; SHOULDER_NON_POSITIVE a rho is <= 0;
 *   SHOULDER_SINGULAR         |share(theta0)| < SHOULDER_THREE_SHARE_MIN;
 *   SHOULDER_NOT_CONVERGED    no convergence, or a non-finite step or pose;
 *   SHOULDER_SINGULAR         |share(theta)| < SHOULDER_THREE_SHARE_MIN at the solution;
 *   SHOULDER_WRONG_BRANCH     max |theta - theta0| > SHOULDER_THREE_MAX_JUMP, or on the
 *                             SHOULDER_THREE_PATH_POINTS points of the segment theta0 -> theta
 *                             |share| < SHOULDER_THREE_SHARE_MIN or its sign changes;
 *   SHOULDER_NOT_CONVERGED    the RMS of the three leg residuals > factor * sigma;
 *   SHOULDER_OUT_OF_WORKSPACE |theta_i| > half_range + SHOULDER_WORKSPACE_TOL.
 * theta[3] is NaN unless SHOULDER_OK.  Returns SHOULDER_INVALID_ARGUMENT (theta NaN) for
 * excluded_leg outside 0..3.  The defaults: SHOULDER_DEFAULT_SIGMA, _FACTOR, _HALF_RANGE. */
int shoulder_fk_three(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                      const double theta0[3], double theta[3]);

/* shoulder_fk_three with explicit sigma (m), factor and half_range (rad); residual (m, or
 * NULL) gets the RMS of the three used leg residuals, redundancy (m, or NULL) the 4-leg
 * redundancy residual of the pose (informational); both NaN for non-finite/non-positive
 * input (or an invalid excluded_leg), set otherwise. */
int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                         const double theta0[3], double sigma, double factor, double half_range,
                         double theta[3], double *residual, double *redundancy);

/* Batch loops (n samples, layouts as above; status n, each or NULL where noted). */
void shoulder_ik_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                       double *rho);
void shoulder_ik_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                                double *jac);
/* status may be NULL; returns the count of non-OK samples. */
size_t shoulder_fk_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                  double *jac, int *status);
/* theta0 n x 3 (one start per sample); residual, redundancy (n) and status (n) may each be
 * NULL; returns the count of non-OK samples. */
size_t shoulder_fk_three_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                                  int excluded_leg, const double *theta0, double sigma,
                                  double factor, double half_range, double *theta,
                                  double *residual, double *redundancy, int *status);
"""

_API_SOURCE = """
/* The first status of the input checks (NaN/inf before non-positive), or SHOULDER_OK. */
static int check_legs(const double rho[4], int excluded_leg)
{
    int k;
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !isfinite(rho[k])) {
            return SHOULDER_NON_FINITE;
        }
    }
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !(rho[k] > 0.0)) {
            return SHOULDER_NON_POSITIVE;
        }
    }
    return SHOULDER_OK;
}

static void set_nan(double *x, size_t n)
{
    size_t k;
    for (k = 0; k < n; ++k) {
        x[k] = NAN;
    }
}

void shoulder_ik(const shoulder_coefficients *c, const double theta[3], double rho[4])
{
    shoulder_gen_ik(c, theta, rho);
}

void shoulder_ik_jacobian(const shoulder_coefficients *c, const double theta[3], double jac[12])
{
    shoulder_gen_ik_jacobian(c, theta, jac);
}

/* Shoulder.fk(method="closed", refine=False) check for check; raw (or NULL) gets the angles. */
static int fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *raw,
                   double *residual, double *redundancy)
{
    double th[3], det, res, red, branch, reach, sin_angle, disc, margin;
    int status = check_legs(rho, -1);
    int k;
    if (status != SHOULDER_OK) {
        set_nan(theta, 3);
        if (raw) set_nan(raw, 3);
        if (residual) *residual = NAN;
        if (redundancy) *redundancy = NAN;
        return status;
    }
    shoulder_gen_fk_closed(c, rho, th, &det, &res, &red, &branch, &reach, &sin_angle, &disc,
                           &margin);
    (void)det;
    (void)branch;
    (void)sin_angle;
    if (!(reach > 0.0) || !(disc >= 0.0) || !isfinite(th[0]) || !isfinite(th[1])
        || !isfinite(th[2])) {
        status = SHOULDER_UNREACHABLE;
    } else if (margin < 2.0 * factor * sigma) {
        status = SHOULDER_SINGULAR;
    } else if (!(fabs(red) <= factor * sigma)) {
        status = SHOULDER_INCONSISTENT;
    } else {
        for (k = 0; k < 3; ++k) {
            if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    for (k = 0; k < 3; ++k) {
        if (raw) raw[k] = th[k];
        theta[k] = status == SHOULDER_OK ? th[k] : NAN;
    }
    if (residual) *residual = res;
    if (redundancy) *redundancy = red;
    return status;
}

int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy)
{
    return fk_core(c, rho, sigma, factor, half_range, theta, NULL, residual, redundancy);
}

int shoulder_fk(const shoulder_coefficients *c, const double rho[4], double theta[3],
                double *residual)
{
    return fk_core(c, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                   SHOULDER_DEFAULT_HALF_RANGE, theta, NULL, residual, NULL);
}

int shoulder_fk_jacobian(const shoulder_coefficients *c, const double rho[4], double jac[12])
{
    int status = check_legs(rho, -1);
    int k;
    if (status == SHOULDER_OK) {
        shoulder_gen_fk_jacobian(c, rho, jac);
        for (k = 0; k < 12; ++k) {
            if (!isfinite(jac[k])) {
                status = SHOULDER_UNREACHABLE;
            }
        }
    }
    if (status != SHOULDER_OK) {
        set_nan(jac, 12);
    }
    return status;
}

size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = fk_core(c, rho + 4 * i, sigma, factor, half_range, theta + 3 * i,
                              raw_theta ? raw_theta + 3 * i : NULL,
                              residual ? residual + i : NULL,
                              redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

size_t shoulder_fk_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                         double *theta, double *residual, int *status)
{
    return shoulder_fk_batch_ex(c, n, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                                SHOULDER_DEFAULT_HALF_RANGE, theta, residual, NULL, NULL,
                                status);
}

/* The four 3x3 minors of the leg Jacobian at theta: dets[k] = det(J without row k). */
static void three_leg_dets(const shoulder_coefficients *c, const double theta[3], double dets[4])
{
    double jac[12];
    int k;
    shoulder_gen_ik_jacobian(c, theta, jac);
    for (k = 0; k < 4; ++k) {
        const double *a = jac + 3 * (k == 0 ? 1 : 0);
        const double *b = jac + 3 * (k <= 1 ? 2 : 1);
        const double *d = jac + 3 * (k <= 2 ? 3 : 2);
        dets[k] = a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0])
                  + a[2] * (b[0] * d[1] - b[1] * d[0]);
    }
}

/* det J3 / sqrt(sum of the four dets^2): the signed share of the three legs without
 * excluded_leg in the 4-leg conditioning (forward.three_leg_share). */
static double three_leg_share(const shoulder_coefficients *c, const double theta[3],
                              int excluded_leg)
{
    double dets[4];
    three_leg_dets(c, theta, dets);
    return dets[excluded_leg]
           / sqrt(dets[0] * dets[0] + dets[1] * dets[1] + dets[2] * dets[2] + dets[3] * dets[3]);
}

/* The sign as numpy.sign: -1, 0, 1, NaN for NaN (so a NaN never matches). */
static double sign_of(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x));
}

/* Solve m x = b (3x3, row-major) by Gaussian elimination with partial pivoting. */
static void solve3(const double m_in[9], const double b_in[3], double x[3])
{
    double m[9], b[3];
    int i, j, k;
    for (i = 0; i < 9; ++i) m[i] = m_in[i];
    for (i = 0; i < 3; ++i) b[i] = b_in[i];
    for (k = 0; k < 3; ++k) {
        int p = k;
        for (i = k + 1; i < 3; ++i) {
            if (fabs(m[3 * i + k]) > fabs(m[3 * p + k])) p = i;
        }
        if (p != k) {
            double t;
            for (j = 0; j < 3; ++j) {
                t = m[3 * k + j];
                m[3 * k + j] = m[3 * p + j];
                m[3 * p + j] = t;
            }
            t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        for (i = k + 1; i < 3; ++i) {
            const double f = m[3 * i + k] / m[3 * k + k];
            for (j = k; j < 3; ++j) {
                m[3 * i + j] -= f * m[3 * k + j];
            }
            b[i] -= f * b[k];
        }
    }
    for (i = 2; i >= 0; --i) {
        double s = b[i];
        for (j = i + 1; j < 3; ++j) {
            s -= m[3 * i + j] * x[j];
        }
        x[i] = s / m[3 * i + i];
    }
}

/* Newton on the three legs without excluded_leg from theta0; returns 1 if converged. */
static int three_leg_newton(const shoulder_coefficients *c, const double rho[4],
                            int excluded_leg, const double theta0[3], double th[3])
{
    double jac[12], j3[9], rho_hat[4], r3[3], step[3];
    int it, i, j, r;
    for (i = 0; i < 3; ++i) th[i] = theta0[i];
    for (it = 0; it < SHOULDER_THREE_MAX_ITER; ++it) {
        double big = 0.0;
        shoulder_gen_ik(c, th, rho_hat);
        shoulder_gen_ik_jacobian(c, th, jac);
        for (i = 0, r = 0; i < 4; ++i) {
            if (i == excluded_leg) continue;
            r3[r] = rho[i] - rho_hat[i];
            for (j = 0; j < 3; ++j) j3[3 * r + j] = jac[3 * i + j];
            ++r;
        }
        solve3(j3, r3, step);
        if (!isfinite(step[0]) || !isfinite(step[1]) || !isfinite(step[2])) {
            return 0;
        }
        for (i = 0; i < 3; ++i) {
            th[i] += step[i];
            big = fmax(big, fabs(step[i]));
        }
        if (big < SHOULDER_THREE_STEP_TOL) {
            return isfinite(th[0]) && isfinite(th[1]) && isfinite(th[2]);
        }
    }
    return 0;
}

int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                         const double theta0[3], double sigma, double factor, double half_range,
                         double theta[3], double *residual, double *redundancy)
{
    double th[3], share0, share1, sq = 0.0, res4, red, legs[4];
    int status, converged, singular, wrong = 0, i, k;
    set_nan(theta, 3);
    if (residual) *residual = NAN;
    if (redundancy) *redundancy = NAN;
    if (excluded_leg < 0 || excluded_leg > 3) {
        return SHOULDER_INVALID_ARGUMENT;
    }
    status = check_legs(rho, excluded_leg); /* the excluded sensor is known bad */
    if (status == SHOULDER_OK
        && (!isfinite(theta0[0]) || !isfinite(theta0[1]) || !isfinite(theta0[2]))) {
        status = SHOULDER_NON_FINITE;
    }
    if (status != SHOULDER_OK) {
        return status;
    }
    converged = three_leg_newton(c, rho, excluded_leg, theta0, th);
    share0 = three_leg_share(c, theta0, excluded_leg);
    share1 = converged ? three_leg_share(c, th, excluded_leg) : share0;
    singular = !(fabs(share0) >= SHOULDER_THREE_SHARE_MIN)
               || !(fabs(share1) >= SHOULDER_THREE_SHARE_MIN);
    for (i = 0; i < 3; ++i) {
        if (!(fabs(th[i] - theta0[i]) <= SHOULDER_THREE_MAX_JUMP)) wrong = 1;
    }
    for (k = 1; k < SHOULDER_THREE_PATH_POINTS - 1; ++k) {
        const double a = (double)k / (double)(SHOULDER_THREE_PATH_POINTS - 1);
        double p[3], sh;
        for (i = 0; i < 3; ++i) p[i] = theta0[i] + a * (th[i] - theta0[i]);
        sh = three_leg_share(c, p, excluded_leg);
        if (!(fabs(sh) >= SHOULDER_THREE_SHARE_MIN) || sign_of(sh) != sign_of(share0)) wrong = 1;
    }
    if (sign_of(share1) != sign_of(share0)) wrong = 1;
    shoulder_gen_leg_check(c, rho, th, &res4, &red, legs);
    (void)res4;
    for (i = 0; i < 4; ++i) {
        if (i != excluded_leg) sq += legs[i] * legs[i];
    }
    if (residual) *residual = sqrt(sq / 3.0);
    if (redundancy) *redundancy = red;
    if (!(fabs(share0) >= SHOULDER_THREE_SHARE_MIN)) {
        status = SHOULDER_SINGULAR;
    } else if (!converged) {
        status = SHOULDER_NOT_CONVERGED;
    } else if (singular) {
        status = SHOULDER_SINGULAR;
    } else if (wrong) {
        status = SHOULDER_WRONG_BRANCH;
    } else if (!(sqrt(sq / 3.0) <= factor * sigma)) {
        status = SHOULDER_NOT_CONVERGED;
    } else {
        for (i = 0; i < 3; ++i) {
            if (fabs(th[i]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    if (status == SHOULDER_OK) {
        for (i = 0; i < 3; ++i) theta[i] = th[i];
    }
    return status;
}

int shoulder_fk_three(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                      const double theta0[3], double theta[3])
{
    return shoulder_fk_three_ex(c, rho, excluded_leg, theta0, SHOULDER_DEFAULT_SIGMA,
                                SHOULDER_DEFAULT_FACTOR, SHOULDER_DEFAULT_HALF_RANGE, theta,
                                NULL, NULL);
}

void shoulder_ik_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                       double *rho)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_ik(c, theta + 3 * i, rho + 4 * i);
    }
}

void shoulder_ik_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                                double *jac)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_ik_jacobian(c, theta + 3 * i, jac + 12 * i);
    }
}

size_t shoulder_fk_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                  double *jac, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_jacobian(c, rho + 4 * i, jac + 12 * i);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

size_t shoulder_fk_three_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                                  int excluded_leg, const double *theta0, double sigma,
                                  double factor, double half_range, double *theta,
                                  double *residual, double *redundancy, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_three_ex(c, rho + 4 * i, excluded_leg, theta0 + 3 * i, sigma,
                                           factor, half_range, theta + 3 * i,
                                           residual ? residual + i : NULL,
                                           redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}
"""

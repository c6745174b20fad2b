"""The one definition of the status codes and the runtime constants.

The generator writes both into generated/: the Python ``Status`` enum and constants
(``generated/schema.py``, which ``shoulder_sym`` imports) and the C ``shoulder_status``
enum and ``SHOULDER_*`` macros (``generated/shoulder_gen.h``).  Nothing else defines them.
"""

from __future__ import annotations

import math
import textwrap

from .closed_form import CIRCLE_SWITCH

#: (name, value, reason, what to do). When several apply to a sample, the first in this
#: order is reported.
STATUSES = (
    ("OK", 0, "ok", "use theta"),
    ("NON_FINITE", 1, "a leg length is NaN or infinite",
     "check the sensor read-out; with one leg known bad use the three-leg mode"),
    ("NON_POSITIVE", 2, "a leg length is not positive",
     "check the sensor's zero and units (m)"),
    ("UNREACHABLE", 3, "no real orientation has these leg lengths",
     "the legs are far from any pose: a gross sensor fault or the wrong coefficients"),
    ("SINGULAR", 4,
     "singular or ambiguous: more than one pose fits the legs within the noise",
     "do not use theta; keep the previous pose or move away from the singular set"),
    ("INCONSISTENT", 5, "the legs are inconsistent (redundancy residual above tolerance)",
     "a leg sensor is faulty or sigma is too small; find the leg (faults module)"),
    ("NOT_CONVERGED", 6, "the iterative solver did not converge",
     "use the closed form, or a better theta0"),
    ("OUT_OF_WORKSPACE", 7, "the pose is outside the declared workspace",
     "the pose is not clipped: widen half_range if the motion is legitimate"),
    ("WRONG_BRANCH", 8,
     "three legs: no solution within THREE_THETA0_TOL (plus noise) of theta0",
     "give theta0 as the setpoint or the previous pose"),
)

#: The C API's code for an invalid argument, first in the C enum (every other check comes
#: after it): (name, value, reason, what to do).  C only: Python raises InputError naming the
#: argument instead, so ``shoulder_sym.Status`` (the codes an FKResult can hold) leaves it out
#: and its docstring says so.
INVALID_ARGUMENT_STATUS = (
    "INVALID_ARGUMENT", -1,
    "an argument is invalid: sigma, factor or half_range not finite and > 0, or "
    "excluded_leg not in 0..3; a batch gives it to every sample",
    "fix the call (Python raises InputError instead)")
INVALID_ARGUMENT = INVALID_ARGUMENT_STATUS[1]

#: name -> (value, doc): defaults and tolerances shared by the Python runtime and the C API.
CONSTANTS = {
    "CIRCLE_SWITCH": (CIRCLE_SWITCH, "|sin_angle| below which fk_closed uses its circle branch"),
    "DEFAULT_SIGMA": (1e-5, "default leg-length noise level sigma (m): LVDT resolution, 10 um"),
    "DEFAULT_FACTOR": (6.0, "|redundancy| > FACTOR * sigma is INCONSISTENT; the redundancy "
                            "residual is N(0, sigma^2), so 6 gives a 2e-9 false-alarm rate"),
    "DEFAULT_HALF_RANGE": (math.pi / 6, "default workspace |theta_i| <= pi/6 (rad), the paper's"),
    "WORKSPACE_TOL": (1e-9, "tolerance (rad) on the workspace bound (boundary poses pass)"),
    "MAX_HALF_RANGE": (math.pi / 3, "largest workspace half range (rad) a Shoulder accepts: "
                                    "the range over which the acceptance test is verified"),
    "ACCEPT_FACTOR": (4.0, "a four-leg answer is within the noise of the maximum-likelihood "
                           "pose when the explained part of its leg residual, |r - (n.r) n|, "
                           "is <= ACCEPT_FACTOR * sigma (a Mahalanobis distance in the "
                           "Cramer-Rao metric); the closed form polishes by Gauss-Newton where "
                           "it is not, iterative methods are NOT_CONVERGED"),
    "ALT_SCREEN": (60.0, "ambiguity screen: an alternative of the closed form whose other-row "
                         "residual is below ALT_SCREEN * sigma (m of leg length) is polished "
                         "and tested as a second solution"),
    "MIRROR_SCREEN": (300.0, "ambiguity screen: the mirror (-theta_x, -theta_y, theta_z) of "
                             "an answer whose legs are within MIRROR_SCREEN * sigma of the "
                             "readings is polished and tested as a second solution (the "
                             "near-symmetric pair of assembly modes beyond +-30 deg)"),
    "AMBIGUITY_FACTOR": (5.0, "of the accepted poses the one with the smallest |redundancy| "
                              "is the answer; another, distinct one whose squared redundancy "
                              "is within (AMBIGUITY_FACTOR sigma)^2 of it makes the sample "
                              "SINGULAR (its posterior odds exceed exp(-12.5) = 4e-6)"),
    "REFINE_MAX_ITER": (20, "Gauss-Newton on the four legs (refine, polish): at most this "
                            "many steps"),
    "REFINE_STEP_TOL": (1e-13, "Gauss-Newton on the four legs: stops (the pose to machine "
                               "precision) once a step moved every angle less (rad)"),
    "REFINE_CONVERGED_TOL": (1e-10, "Gauss-Newton on the four legs: converged when its last "
                                    "step (the one that stopped it, or the REFINE_MAX_ITER-th) "
                                    "moved every angle less (rad): far above the step's "
                                    "rounding floor (~1e-16 rad), so that starts one ulp "
                                    "apart (numpy's and C's atan2) get one verdict, and "
                                    "below 2e-5 Cramer-Rao std for sigma >= 1 um (the paper's "
                                    "robot, +-60 deg: the std is >= 7.7 sigma rad/m)"),
    "REFINE_MAX_STEP": (2.0, "Gauss-Newton on the four legs: a step larger than this (rad, "
                             "any angle) abandons the polish (not converged): it has left "
                             "its start's neighbourhood, and from there the iterates are "
                             "chaotic (a one-ulp change of the start, as between numpy's and "
                             "C's atan2, sends them to different poses)"),
    "LEGMODEL_MAX_ITER": (30, "general-model FK: at most this many Gauss-Newton steps"),
    "GENERAL_CERTIFY_TOL": (1e-10, "general-model FK: the polish of a candidate certifies "
                                   "convergence when every component of the next "
                                   "Gauss-Newton step is at most this (rad); the step is "
                                   "applied"),
    "GENERAL_NEWTON_TOL": (3e-8, "general-model FK: the fast pass certifies convergence when "
                                 "every component of its check's Newton step is at most this "
                                 "(rad) and the Newton matrix is positive definite; the step "
                                 "is applied, and Newton's quadratic convergence leaves an "
                                 "error of order C tol^2 (C <= 7 measured at +-30 deg, ~30 "
                                 "at +-60 deg: <= 3e-14 rad)"),
    "GENERAL_NEWTON_NEAR": (1e-3, "general-model FK: a polished candidate whose Gauss-Newton "
                                  "step is at most this (rad, every angle) but not certified "
                                  "continues with Newton checks (certified as the fast pass): "
                                  "Newton's quadratic region, C |w| << 1 with C <= ~30 (at "
                                  "1e-2 a 3 mm robot's polish at +-60 deg, 100 um, went "
                                  "numpy and C different ways from 1-ulp different starts)"),
    "GENERAL_EXTEND_ITER": (10, "general-model FK: a sample the fast pass did not certify "
                                "takes up to this many more Gauss-Newton steps (the check "
                                "kernel, applied) before the current solver"),
    "GENERAL_SCREEN_STEPS": (2, "general-model FK: a screened ambiguity candidate takes this "
                                "many plain Gauss-Newton steps before its polish checks each "
                                "step (none converges in fewer from a start that far)"),
    "GENERAL_SAME_TOL": (1e-9, "general-model FK: a polished ambiguity candidate within this "
                               "(rad, every angle) of the answer is the answer's own minimum "
                               "(not distinct, no better fit)"),
    "GENERAL_NEAR_TOL": (1e-3, "general-model FK: a screened ambiguity candidate whose "
                               "rotation after GENERAL_SCREEN_STEPS plain steps is within "
                               "this of the answer's in every entry (about this in rad) "
                               "has come back to the answer's basin: not polished further, "
                               "never a second pose"),
    "LEGMODEL_STEP_TOL": (1e-13, "general-model FK: converged when every angle moved less "
                                 "(rad)"),
    "LEGMODEL_RCOND_MIN": (1e-8, "general-model FK: J^T J with a smaller reciprocal condition "
                                 "number at the solution is SINGULAR"),
    "DISTINCT_FACTOR": (6.0, "two accepted poses are distinct solutions (SINGULAR) when their "
                             "Cramer-Rao (Mahalanobis) distance exceeds DISTINCT_FACTOR"),
    "NEAR_FACTOR": (1.0, "ambiguity candidates: the polish of a candidate stops, the candidate "
                         "not distinct, once an iterate is within NEAR_FACTOR Cramer-Rao units "
                         "of an answer within ACCEPT_FACTOR sigma of its maximum-likelihood "
                         "pose; (DISTINCT_FACTOR - ACCEPT_FACTOR) / 2: the iterate is then "
                         "nearer that pose than any distinct one"),
    "THREE_MAX_ITER": (12, "three-leg FK: at most this many Newton steps polishing each "
                           "closed-form candidate on the three legs"),
    "THREE_MAX_STEP": (0.5, "three-leg FK: a Newton step larger than this (rad, any angle) "
                            "abandons the seed (no root near it)"),
    "THREE_STEP_TOL": (1e-13, "three-leg FK: a candidate has converged when every angle "
                              "moved less (rad)"),
    "THREE_THETA0_TOL": (0.05, "three-leg FK: the default guess tolerance theta0_tol, the "
                               "caller's bound on |theta0_i - theta_i| (rad); a candidate is "
                               "plausible within it plus factor * sigma * spread_i, OK needs "
                               "exactly one plausible candidate and no other within "
                               "THREE_MARGIN * theta0_tol (plus noise)"),
    "THREE_RESIDUAL_TOL": (1e-15, "three-leg FK: a candidate has also converged when every "
                                  "used leg's residual rho - ik(theta) is within this (m): a "
                                  "root to rounding, where an ill-conditioned step stalls "
                                  "above THREE_STEP_TOL"),
    "THREE_MARGIN": (2.0, "three-leg FK: OK needs the chosen branch within theta0_tol of "
                          "theta0 and every other branch further than THREE_MARGIN * "
                          "theta0_tol (plus noise, every angle's max-abs distance): no "
                          "wrong branch is OK while |theta0 - truth| < THREE_MARGIN * "
                          "theta0_tol"),
    "THREE_SEARCH_ITER": (30, "three-leg FK without a guess: Levenberg-Marquardt steps of the "
                              "workspace search from each complex or unconverged closed-form "
                              "seed (a workspace pose explaining the three legs within "
                              "FACTOR * sigma that is no candidate: SINGULAR)"),
    "THREE_SEARCH_LAMBDA": (1e-3, "three-leg FK: the workspace search's first "
                                  "Levenberg-Marquardt damping (relative to diag J^T J)"),
    "THREE_SEARCH_STEP_TOL": (1e-9, "three-leg FK: the workspace search from a seed stops "
                                    "once a trial step moves every angle less (rad)"),
    "THREE_SAME_TOL": (1e-9, "three-leg FK: a complex-seeded candidate closer than this (rad, "
                             "every angle) to another one is the same pose"),
    "THREE_LOCAL_STEP": (0.03, "three-leg FK: before a lone plausible branch is OK, Newton from "
                               "it displaced by +-d along each angle, d = THREE_LOCAL_STEP "
                               "* 2^k, k < THREE_LOCAL_SCALES (rad): a root found there that "
                               "is none of the candidates and lies within the margin of "
                               "theta0 (in the workspace without one) is the near partner "
                               "the enumeration missed (SINGULAR)"),
    "THREE_LOCAL_SCALES": (3, "three-leg FK: the number of displacements of the local root "
                              "search (THREE_LOCAL_STEP)"),
}


def _literal(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"constant {value!r} has no literal form")
    return repr(value)  # shortest round-trip repr: Python and C read the same double


def python_module(template: str, header: str) -> str:
    """generated/schema.py from derivation/templates/schema.py.in."""
    from string import Template

    members = "\n".join(f"    {name} = {value}  #: {reason}"
                        for name, value, reason, _ in STATUSES)
    reasons = "\n".join(f"    {value}: {reason!r}," for _, value, reason, _ in STATUSES)
    actions = "\n".join(f"    {value}: {action!r}," for _, value, _, action in STATUSES)
    consts = "\n\n".join(f"#: {doc}\n{name} = {_literal(value)}"
                         for name, (value, doc) in CONSTANTS.items())
    return Template(template).substitute(header=header, members=members, reasons=reasons,
                                         actions=actions, constants=consts,
                                         invalid=INVALID_ARGUMENT,
                                         invalid_reason=textwrap.fill(
                                             INVALID_ARGUMENT_STATUS[2] + ".", width=88,
                                             initial_indent="    ",
                                             subsequent_indent="    "))


def c_declarations() -> str:
    """The ``SHOULDER_*`` macros and the ``shoulder_status`` enum for generated/shoulder_gen.h."""
    parts = []
    for name, (value, doc) in CONSTANTS.items():
        parts.append(f"/* {doc} */\n#define SHOULDER_{name} {_literal(value)}")
    enum = ["/* Status of a call and of each sample (shoulder_sym.Status: the same codes and",
            " * meanings, except SHOULDER_INVALID_ARGUMENT, which is C only: Python raises",
            " * InputError for a bad argument).  When several apply, the first in this order",
            " * is reported. */",
            "typedef enum {"]
    rows = (INVALID_ARGUMENT_STATUS,) + STATUSES
    for k, (name, value, reason, _) in enumerate(rows):
        comma = "," if k + 1 < len(rows) else ""
        enum.append(f"    SHOULDER_{name} = {value}{comma} /* {reason} */")
    enum.append("} shoulder_status;")
    parts.append("\n".join(enum))
    return "\n\n".join(parts)

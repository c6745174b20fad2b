"""C99 emitter: ``generated/shoulder_gen.h`` and ``generated/shoulder_gen.c``.

The ``shoulder_gen_*`` kernels print the SAME :class:`CseResult` as the numpy module
(:func:`codegen.c_function_body`), so C and numpy perform the same operations in the same
order; compiled with ``-ffp-contract=off`` they agree bit for bit except where the maths
libraries differ (numpy's SIMD ``arctan2``: 1 ulp).  The header also carries the status
enum and constants of :mod:`derivation.schema`.  The public API (``shoulder_fk`` and
friends: checks, statuses, three-leg solve, batch loops) is hand-written C in ``src/c/``.
"""

from __future__ import annotations

import hashlib
import math
from string import Template

import sympy as sp

from . import schema
from .codegen import (
    HEADER_LINES,
    CCodePrinter,
    CseResult,
    c_function_body,
    constant_symbols,
    specialise,
    split_condition,
)
from .model import COEFFICIENT_SYMBOLS

PREFIX = "shoulder_gen_"
HEADER = "shoulder_gen.h"
SOURCE = "shoulder_gen.c"
INLINE_HEADER = "shoulder_gen_inline.h"

# Input groups of a FunctionSpec -> (C parameter, its name, how to read symbol k).
_INPUTS = {
    "coefficients": ("const shoulder_coefficients *c", "c", lambda s, k: f"c->{s}"),
    "geometry": ("const double geometry[5]", "geometry", lambda s, k: f"geometry[{k}]"),
    "theta": ("const double theta[3]", "theta", lambda s, k: f"theta[{k}]"),
    "rho": ("const double rho[4]", "rho", lambda s, k: f"rho[{k}]"),
    "legmodel": ("const double model[28]", "model", lambda s, k: f"model[{k}]"),
    # derivation/dynamics.py
    "theta_dot": ("const double theta_dot[3]", "theta_dot", lambda s, k: f"theta_dot[{k}]"),
    "theta_ddot": ("const double theta_ddot[3]", "theta_ddot",
                   lambda s, k: f"theta_ddot[{k}]"),
    "load": ("const double load[9]", "load", lambda s, k: f"load[{k}]"),
    "gravity": ("const double gravity[3]", "gravity", lambda s, k: f"gravity[{k}]"),
    "trig": ("const double trig[6]", "trig", lambda s, k: f"trig[{k}]"),
    "rotation": ("const double S[9]", "S", lambda s, k: f"S[{k}]"),
}


def _input(group: str, syms) -> tuple:
    """(C parameter, its name, how to read symbol k) of an input group."""
    if group == "constants":  # codegen.hoist_constants: a vector of model constants
        return (f"const double constants[{len(syms)}]", "constants",
                lambda s, k: f"constants[{k}]")
    if group not in _INPUTS:
        raise ValueError(f"input group {group!r} has no C form")
    return _INPUTS[group]


def _signature(res: CseResult) -> str:
    spec = res.spec
    params = []
    for group, syms, _ in spec.inputs:
        params.append(_input(group, syms)[0])
    groups = {g for g, _, _ in spec.inputs}
    for out in spec.outputs:
        if out.name in groups or out.name == "c":
            raise ValueError(f"{spec.name}: output {out.name!r} clashes with an input")
        params.append(f"double *{out.name}" if not out.shape
                      else f"double {out.name}[{math.prod(out.shape)}]")
    static = "SHOULDER_GEN_INLINE " if spec.inline else ""
    return f"{static}void {PREFIX}{spec.name}({', '.join(params)})"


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
        _, param, read = _input(group, syms)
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
        pr = CCodePrinter(constant_symbols(spec, res.replacements))
        body.append(f"    return {pr.doprint(extra)};")
    return body


def _function(res: CseResult) -> str:
    """The C function of ``res``, split like the numpy one (see codegen.split_condition):
    the 'if' specialisation on every call, the 'else' one where its condition fails."""
    spec = res.spec
    head = _doc_comment(res) + [_signature(res)]
    cond = split_condition(res)
    if cond is None:
        return "\n".join(head + ["{", *_body(res), "}"]) + "\n"
    n = len(res.outputs)
    repl_t, outs_t = specialise(res, cond, True)
    repl_f, outs_f = specialise(res, cond, False)
    if len(outs_t) != n + 1 or len(outs_f) != n:
        raise ValueError(f"{spec.name}: unexpected specialisation of {cond}")
    sig = _signature(res)
    params = sig[sig.index("(") + 1:-1]
    args = [_input(g, syms)[1] for g, syms, _ in spec.inputs] + [o.name for o in spec.outputs]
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


def header(results: list, template: str, source_sha256: str) -> str:
    """generated/shoulder_gen.h from derivation/templates/shoulder_gen.h.in."""
    protos = ["/* ---- Generated functions (one CSE pass each, shared with numpy) ---- */"]
    for r in results:
        if r.spec.inline:
            continue  # defined in INLINE_HEADER
        protos.append("\n".join(_doc_comment(r)) + "\n" + _signature(r) + ";")
        if [o.name for o in r.spec.outputs] == ["constants"]:  # codegen.hoist_constants
            size = math.prod(r.spec.outputs[0].shape)
            protos[-1] += (f"\n/* The length of {PREFIX}{r.spec.name}'s output. */\n"
                           f"#define {PREFIX.upper()}{r.spec.name.upper()}_SIZE {size}")
    fields = ", ".join(str(s) for s in COEFFICIENT_SYMBOLS)
    text = Template(template).substitute(
        header="\n".join(f" * {ln}".rstrip() for ln in HEADER_LINES),
        declarations=schema.c_declarations(), fields=f"double {fields};",
        sha256=source_sha256, prototypes="\n\n".join(protos))
    return text.rstrip("\n") + "\n"


def source(results: list) -> str:
    parts = [_comment_block([*HEADER_LINES, "", "C99 kernels; see shoulder_gen.h. Compile "
                             "with -ffp-contract=off to match the numpy",
                             "module operation for operation."])]
    parts.append(f'#include "{HEADER}"\n\n#include <math.h>\n')
    parts.extend(_function(r) for r in results if not r.spec.inline)
    return "\n".join(parts).rstrip("\n") + "\n"


def inline_header(results: list, template: str) -> str:
    """generated/shoulder_gen_inline.h (derivation/templates/shoulder_gen_inline.h.in): the
    kernels with ``inline=True`` as static inline functions, for loops that the compiler
    vectorises across samples (src/c/fk_fast.c)."""
    body = "\n".join("\n".join([*_doc_comment(r), _signature(r), "{", *_body(r), "}"]) + "\n"
                     for r in results if r.spec.inline)
    text = Template(template).substitute(
        header="\n".join(f" * {ln}".rstrip() for ln in HEADER_LINES), functions=body)
    return text.rstrip("\n") + "\n"


def c_files(results: list, header_template: str, inline_template: str) -> dict[str, str]:
    """The generated C headers and source (kernels of the specs with ``c=True``), by name.
    SHOULDER_SOURCE_SHA256 digests the source and the inline header together."""
    c_results = [r for r in results if r.spec.c]
    src = source(c_results)
    inline = inline_header(c_results, inline_template)
    digest = hashlib.sha256((src + inline).encode("utf-8")).hexdigest()
    return {HEADER: header(c_results, header_template, digest), SOURCE: src,
            INLINE_HEADER: inline}

/*
 * shoulder_sym._ckin: CPython binding of the C99 kinematics API (src/c/shoulder_kinematics.c
 * over the generated kernels generated/shoulder_gen.c, built into this extension by setup.py).
 *
 * Why a small CPython extension and not cffi or ctypes: the scalar path must cost <= 2 us
 * per call; measured for this kind of call, a CPython extension takes ~0.15 us, cffi API
 * mode ~0.9 us with Python objects in and out, ctypes ~2 us.  It also needs nothing at build
 * time but a C compiler and the Python headers (no numpy headers: batches use the buffer
 * protocol).  The Python wrapper (cbackend.py) converts inputs once to C-contiguous float64,
 * allocates the outputs with numpy, and these functions loop in C over the buffers without
 * copies, with the GIL released.
 *
 * Coefficients are passed as a tuple of 7 floats (A..G, m^2).  Buffers must be C-contiguous,
 * native float64 ("d") or C int ("i", for statuses), with the exact sizes the wrapper makes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "shoulder_kinematics.h"
#include "vector_libm.h"

/* shoulder_fk_result is 12 doubles with no padding: Python passes an (n, 12) float64 array. */
#define FK_RESULT_DOUBLES 12
typedef char fk_result_is_12_doubles[sizeof(shoulder_fk_result) == FK_RESULT_DOUBLES * sizeof(double)
                                     ? 1 : -1];

static int parse_coefficients(PyObject *obj, shoulder_coefficients *c)
{
    double v[7];
    Py_ssize_t k;
    if (!PyTuple_Check(obj) || PyTuple_GET_SIZE(obj) != 7) {
        PyErr_SetString(PyExc_TypeError, "coefficients must be a tuple of 7 floats (A..G, m^2)");
        return -1;
    }
    for (k = 0; k < 7; ++k) {
        v[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(obj, k));
        if (v[k] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    c->A = v[0];
    c->B = v[1];
    c->C = v[2];
    c->D = v[3];
    c->E = v[4];
    c->F = v[5];
    c->G = v[6];
    return 0;
}

/* Get a C-contiguous buffer of `count` items of kind 'd' (double) or 'i' (int);
 * count < 0: any multiple of -count (the number of rows is returned via *rows). */
static int get_buffer(PyObject *obj, Py_buffer *view, int writable, char kind,
                      Py_ssize_t count, Py_ssize_t *rows, const char *name)
{
    const char *f;
    Py_ssize_t itemsize = kind == 'd' ? (Py_ssize_t)sizeof(double) : (Py_ssize_t)sizeof(int);
    Py_ssize_t items;
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        return -1;
    }
    f = view->format ? view->format : "B";
    if (f[0] == '@' || f[0] == '=') {
        ++f;
    }
    if (f[0] != kind || f[1] != '\0' || view->itemsize != itemsize) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous %s buffer; got format '%s'",
                     name, kind == 'd' ? "float64" : "C int", view->format ? view->format : "B");
        PyBuffer_Release(view);
        return -1;
    }
    items = view->len / itemsize;
    if (count < 0) {
        if (items % (-count) != 0) {
            PyErr_Format(PyExc_ValueError, "%s must hold a multiple of %zd values; got %zd",
                         name, -count, items);
            PyBuffer_Release(view);
            return -1;
        }
        *rows = items / (-count);
    } else if (items != count) {
        PyErr_Format(PyExc_ValueError, "%s must hold %zd values; got %zd", name, count, items);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* Read 4 leg lengths from a float64 buffer (e.g. a (4,) ndarray) or a sequence of numbers. */
static int read_rho(PyObject *obj, double rho[4])
{
    Py_ssize_t k;
    if (PyObject_CheckBuffer(obj)) {
        Py_buffer view;
        if (get_buffer(obj, &view, 0, 'd', 4, NULL, "rho") < 0) {
            return -1;
        }
        for (k = 0; k < 4; ++k) {
            rho[k] = ((const double *)view.buf)[k];
        }
        PyBuffer_Release(&view);
        return 0;
    } else {
        PyObject *seq = PySequence_Fast(obj, "rho must be 4 numbers (m)");
        if (seq == NULL) {
            return -1;
        }
        if (PySequence_Fast_GET_SIZE(seq) != 4) {
            PyErr_Format(PyExc_ValueError, "rho must hold 4 values; got %zd",
                         PySequence_Fast_GET_SIZE(seq));
            Py_DECREF(seq);
            return -1;
        }
        for (k = 0; k < 4; ++k) {
            rho[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, k));
            if (rho[k] == -1.0 && PyErr_Occurred()) {
                Py_DECREF(seq);
                return -1;
            }
        }
        Py_DECREF(seq);
        return 0;
    }
}

/* The arguments of fk1 / fk1_into: coefficients, rho (4 numbers or a C-contiguous float64
 * buffer of 4, m), sigma, factor, half_range (floats). */
static int read_floats(PyObject *const *args, Py_ssize_t count, double *v)
{
    Py_ssize_t k;
    for (k = 0; k < count; ++k) {
        v[k] = PyFloat_AsDouble(args[k]);
        if (v[k] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    return 0;
}

static int parse_fk1(PyObject *const *args, shoulder_coefficients *c, double rho[4],
                     double v[3])
{
    if (parse_coefficients(args[0], c) < 0 || read_rho(args[1], rho) < 0) {
        return -1;
    }
    return read_floats(args + 2, 3, v);
}

/* fk1(coefficients, rho, sigma, factor, half_range)
 *   -> (theta_x, theta_y, theta_z, raw_x, raw_y, raw_z, residual, redundancy,
 *       detectable_1..4, status): one sample through shoulder_fk_full, no arrays (the 12
 *       fields of shoulder_fk_result in order, then the status). */
static PyObject *ckin_fk1(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    shoulder_coefficients c;
    shoulder_fk_result r;
    double rho[4], v[3];
    int status;
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "fk1(coefficients, rho, sigma, factor, half_range)");
        return NULL;
    }
    if (parse_fk1(args, &c, rho, v) < 0) {
        return NULL;
    }
    status = shoulder_fk_full(&c, rho, v[0], v[1], v[2], &r);
    return Py_BuildValue("(ddddddddddddi)", r.theta[0], r.theta[1], r.theta[2], r.raw_theta[0],
                         r.raw_theta[1], r.raw_theta[2], r.residual, r.redundancy,
                         r.detectable[0], r.detectable[1], r.detectable[2], r.detectable[3],
                         status);
}

/* fk1_into(coefficients, rho, sigma, factor, half_range, out) -> status: one sample through
 * shoulder_fk_full, its 12 result doubles written to `out` (a writable C-contiguous float64
 * buffer of 12: the fields of shoulder_fk_result in order).  Shoulder.fk's single-sample
 * fast path: one allocation (out) and no Python floats. */
static PyObject *ckin_fk1_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    shoulder_coefficients c;
    double rho[4], v[3];
    Py_buffer view;
    int status;
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "fk1_into(coefficients, rho, sigma, factor, half_range, out)");
        return NULL;
    }
    if (parse_fk1(args, &c, rho, v) < 0
        || get_buffer(args[5], &view, 1, 'd', FK_RESULT_DOUBLES, NULL, "out") < 0) {
        return NULL;
    }
    status = shoulder_fk_full(&c, rho, v[0], v[1], v[2], (shoulder_fk_result *)view.buf);
    PyBuffer_Release(&view);
    return PyLong_FromLong(status);
}

/* ik1(coefficients, theta_x, theta_y, theta_z) -> (rho_1, rho_2, rho_3, rho_4). */
static PyObject *ckin_ik1(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    shoulder_coefficients c;
    double theta[3], rho[4];
    Py_ssize_t k;
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "ik1(coefficients, theta_x, theta_y, theta_z)");
        return NULL;
    }
    if (parse_coefficients(args[0], &c) < 0) {
        return NULL;
    }
    for (k = 0; k < 3; ++k) {
        theta[k] = PyFloat_AsDouble(args[k + 1]);
        if (theta[k] == -1.0 && PyErr_Occurred()) {
            return NULL;
        }
    }
    shoulder_ik(&c, theta, rho);
    return Py_BuildValue("(dddd)", rho[0], rho[1], rho[2], rho[3]);
}

/* ik(coefficients, theta (n x 3), rho (n x 4, written)) and ik_jacobian(..., jac n x 12). */
static PyObject *ik_common(PyObject *args, int jacobian)
{
    shoulder_coefficients c;
    PyObject *co, *in, *out;
    Py_buffer vin, vout;
    Py_ssize_t n = 0;
    const Py_ssize_t width = jacobian ? 12 : 4;
    if (!PyArg_ParseTuple(args, "OOO", &co, &in, &out) || parse_coefficients(co, &c) < 0) {
        return NULL;
    }
    if (get_buffer(in, &vin, 0, 'd', -3, &n, "theta") < 0) {
        return NULL;
    }
    if (get_buffer(out, &vout, 1, 'd', n * width, NULL, jacobian ? "jac" : "rho") < 0) {
        PyBuffer_Release(&vin);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    if (jacobian) {
        shoulder_ik_jacobian_batch(&c, (size_t)n, (const double *)vin.buf, (double *)vout.buf);
    } else {
        shoulder_ik_batch(&c, (size_t)n, (const double *)vin.buf, (double *)vout.buf);
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&vin);
    PyBuffer_Release(&vout);
    Py_RETURN_NONE;
}

static PyObject *ckin_ik(PyObject *self, PyObject *args)
{
    (void)self;
    return ik_common(args, 0);
}

static PyObject *ckin_ik_jacobian(PyObject *self, PyObject *args)
{
    (void)self;
    return ik_common(args, 1);
}

/* fk(coefficients, rho (n x 4), sigma, factor, half_range, out (n x 12: the fields of
 *    shoulder_fk_result), status (n, int)) -> number of samples whose status is not OK. */
static PyObject *ckin_fk(PyObject *self, PyObject *args)
{
    shoulder_coefficients c;
    PyObject *co, *o[3], *result = NULL;
    Py_buffer v[3];
    double sigma, factor, half_range;
    Py_ssize_t n = 0;
    size_t bad;
    int k, held = 0;
    static const char *const names[3] = {"rho", "out", "status"};
    (void)self;
    if (!PyArg_ParseTuple(args, "OOdddOO", &co, &o[0], &sigma, &factor, &half_range, &o[1],
                          &o[2])
        || parse_coefficients(co, &c) < 0) {
        return NULL;
    }
    if (get_buffer(o[0], &v[0], 0, 'd', -4, &n, names[0]) < 0) {
        return NULL;
    }
    held = 1;
    {
        const Py_ssize_t sizes[3] = {0, FK_RESULT_DOUBLES * n, n};
        for (k = 1; k < 3; ++k) {
            if (get_buffer(o[k], &v[k], 1, k == 2 ? 'i' : 'd', sizes[k], NULL, names[k]) < 0) {
                goto fail;
            }
            held = k + 1;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    bad = shoulder_fk_batch_full(&c, (size_t)n, (const double *)v[0].buf, sigma, factor,
                                 half_range, (shoulder_fk_result *)v[1].buf, (int *)v[2].buf);
    Py_END_ALLOW_THREADS
    result = PyLong_FromSize_t(bad);
fail: /* on success all three buffers are held */
    for (k = 0; k < held; ++k) {
        PyBuffer_Release(&v[k]);
    }
    return result;
}

/* fk_jacobian(coefficients, rho (n x 4), jac (n x 12), status (n, int)) -> count of non-OK. */
static PyObject *ckin_fk_jacobian(PyObject *self, PyObject *args)
{
    shoulder_coefficients c;
    PyObject *co, *rho, *jac, *st;
    Py_buffer vr, vj, vs;
    Py_ssize_t n = 0;
    size_t bad;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOO", &co, &rho, &jac, &st) || parse_coefficients(co, &c) < 0) {
        return NULL;
    }
    if (get_buffer(rho, &vr, 0, 'd', -4, &n, "rho") < 0) {
        return NULL;
    }
    if (get_buffer(jac, &vj, 1, 'd', 12 * n, NULL, "jac") < 0) {
        PyBuffer_Release(&vr);
        return NULL;
    }
    if (get_buffer(st, &vs, 1, 'i', n, NULL, "status") < 0) {
        PyBuffer_Release(&vr);
        PyBuffer_Release(&vj);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    bad = shoulder_fk_jacobian_batch(&c, (size_t)n, (const double *)vr.buf, (double *)vj.buf,
                                     (int *)vs.buf);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&vr);
    PyBuffer_Release(&vj);
    PyBuffer_Release(&vs);
    return PyLong_FromSize_t(bad);
}

/* fk_three(coefficients, rho (n x 4), excluded_leg (0..3), theta0 (n x 3) or None, theta0_tol,
 *          sigma, factor, half_range, theta (n x 3), residual (n), redundancy (n),
 *          status (n, int)) -> count of non-OK. */
static PyObject *ckin_fk_three(PyObject *self, PyObject *args)
{
    shoulder_coefficients c;
    PyObject *co, *o[6], *result = NULL;
    Py_buffer v[6];
    double sigma, factor, half_range, theta0_tol;
    Py_ssize_t n = 0;
    int excluded, k, held = 0, guess;
    size_t bad;
    static const char *const names[6] = {"rho", "theta0", "theta", "residual", "redundancy",
                                         "status"};
    (void)self;
    if (!PyArg_ParseTuple(args, "OOiOddddOOOO", &co, &o[0], &excluded, &o[1], &theta0_tol,
                          &sigma, &factor, &half_range, &o[2], &o[3], &o[4], &o[5])
        || parse_coefficients(co, &c) < 0) {
        return NULL;
    }
    if (excluded < 0 || excluded > 3) {
        PyErr_Format(PyExc_ValueError, "excluded_leg must be 0..3; got %d", excluded);
        return NULL;
    }
    guess = o[1] != Py_None;
    if (get_buffer(o[0], &v[0], 0, 'd', -4, &n, names[0]) < 0) {
        return NULL;
    }
    held = 1;
    {
        const Py_ssize_t sizes[6] = {0, 3 * n, 3 * n, n, n, n};
        for (k = 1; k < 6; ++k) {
            if (k == 1 && !guess) { /* no guess: an empty view, not read */
                v[1].buf = NULL;
                v[1].obj = NULL;
                held = 2;
                continue;
            }
            if (get_buffer(o[k], &v[k], k >= 2, k == 5 ? 'i' : 'd', sizes[k], NULL, names[k])
                < 0) {
                goto fail;
            }
            held = k + 1;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    bad = shoulder_fk_three_batch_tol(&c, (size_t)n, (const double *)v[0].buf, excluded,
                                      guess ? (const double *)v[1].buf : NULL, theta0_tol,
                                      sigma, factor, half_range, (double *)v[2].buf,
                                      (double *)v[3].buf, (double *)v[4].buf, (int *)v[5].buf);
    Py_END_ALLOW_THREADS
    result = PyLong_FromSize_t(bad);
fail: /* on success all six buffers are held (theta0's only with a guess) */
    for (k = 0; k < held; ++k) {
        if (k == 1 && !guess) continue;
        PyBuffer_Release(&v[k]);
    }
    return result;
}

/* General leg model: defined at the end of this file, over src/c/legmodel.c. */
static PyObject *ckin_legmodel_fk(PyObject *self, PyObject *args);
static PyObject *ckin_legmodel_ik(PyObject *self, PyObject *args);
static PyObject *ckin_legmodel_ik_jacobian(PyObject *self, PyObject *args);
/* General-model FK at the closed form's speed: over src/c/general_fk.c, at the end. */
static PyObject *ckin_general_prepare(PyObject *self, PyObject *args);
static PyObject *ckin_general_fk(PyObject *self, PyObject *args);
static PyObject *ckin_general_fk1_into(PyObject *self, PyObject *const *args,
                                       Py_ssize_t nargs);
/* FK from three legs with every result field: over src/c/general_three.c (a general model)
 * and shoulder_fk_three_full (the eq 8 model), at the end. */
static PyObject *ckin_fk_three_full(PyObject *self, PyObject *args);
static PyObject *ckin_atan2_n(PyObject *self, PyObject *args);
static PyObject *ckin_inverse_dynamics(PyObject *self, PyObject *args);
static PyObject *ckin_inverse_dynamics_forces(PyObject *self, PyObject *args);

static PyMethodDef ckin_methods[] = {
    {"fk1", (PyCFunction)(void (*)(void))ckin_fk1, METH_FASTCALL,
     "fk1(coefficients, rho, sigma, factor, half_range) -> (theta_x, theta_y, theta_z, raw_x, "
     "raw_y, raw_z, residual, redundancy, detectable_1, ..., detectable_4, status)"},
    {"fk1_into", (PyCFunction)(void (*)(void))ckin_fk1_into, METH_FASTCALL,
     "fk1_into(coefficients, rho, sigma, factor, half_range, out (12 float64)) -> status"},
    {"ik1", (PyCFunction)(void (*)(void))ckin_ik1, METH_FASTCALL,
     "ik1(coefficients, theta_x, theta_y, theta_z) -> (rho_1, rho_2, rho_3, rho_4)"},
    {"ik", ckin_ik, METH_VARARGS, "ik(coefficients, theta, rho_out)"},
    {"ik_jacobian", ckin_ik_jacobian, METH_VARARGS, "ik_jacobian(coefficients, theta, jac_out)"},
    {"fk", ckin_fk, METH_VARARGS,
     "fk(coefficients, rho, sigma, factor, half_range, out (n x 12: shoulder_fk_result), "
     "status) -> number of non-OK samples"},
    {"fk_jacobian", ckin_fk_jacobian, METH_VARARGS,
     "fk_jacobian(coefficients, rho, jac_out, status_out) -> number of non-OK samples"},
    {"fk_three", ckin_fk_three, METH_VARARGS,
     "fk_three(coefficients, rho, excluded_leg, theta0_or_None, theta0_tol, sigma, factor, "
     "half_range, theta_out, residual_out, redundancy_out, status_out) -> number of non-OK "
     "samples"},
    {"legmodel_fk", ckin_legmodel_fk, METH_VARARGS,
     "legmodel_fk(model, rho, theta0_or_None, sigma, factor, half_range, theta, raw_theta, "
     "residual, redundancy, status) -> number of non-OK samples"},
    {"legmodel_ik", ckin_legmodel_ik, METH_VARARGS, "legmodel_ik(model, theta, rho_out)"},
    {"general_prepare", ckin_general_prepare, METH_VARARGS,
     "general_prepare(model, steps, model_err) -> bytes: the model prepared for general_fk "
     "(shoulder_general_init), once per model"},
    {"general_fk", ckin_general_fk, METH_VARARGS,
     "general_fk(prepared, rho, theta0_or_None, sigma, factor, half_range, out (n x 12: "
     "shoulder_fk_result), status) -> non-OK count"},
    {"general_fk1_into", (PyCFunction)(void (*)(void))ckin_general_fk1_into, METH_FASTCALL,
     "general_fk1_into(prepared, rho, sigma, factor, half_range, out (12 float64)) -> status"},
    {"fk_three_full", ckin_fk_three_full, METH_VARARGS,
     "fk_three_full(model (28 floats) or None, coefficients (7: A..G, a general model's "
     "seed model's), rho, excluded_leg, theta0_or_None, theta0_tol, sigma, factor, "
     "half_range, out (n x 39: shoulder_three_result), status) -> non-OK count"},
    {"legmodel_ik_jacobian", ckin_legmodel_ik_jacobian, METH_VARARGS,
     "legmodel_ik_jacobian(model, theta, jac_out)"},
    {"atan2_n", ckin_atan2_n, METH_VARARGS,
     "atan2_n(y, x, out): out[i] = atan2(y[i], x[i]) through shoulder_atan2_n (vector libm "
     "clone VECTOR_LIBM_ISA)"},
    {"inverse_dynamics", ckin_inverse_dynamics, METH_VARARGS,
     "inverse_dynamics(theta, theta_dot, theta_ddot (n x 3 each), load (9), gravity (3), "
     "torque_out (n x 3))"},
    {"inverse_dynamics_forces", ckin_inverse_dynamics_forces, METH_VARARGS,
     "inverse_dynamics_forces(coefficients, theta, theta_dot, theta_ddot (n x 3 each), "
     "load (9), gravity (3), preload, torque_out (n x 3), forces_out, min_norm_out, "
     "direction_out (n x 4 each))"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef ckin_module = {
    PyModuleDef_HEAD_INIT, "_ckin",
    "Generated C99 kinematics of the hydraulic shoulder (see shoulder_sym.kinematics.cbackend).", -1,
    ckin_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ckin(void)
{
    PyObject *m = PyModule_Create(&ckin_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddObject(m, "DEFAULT_SIGMA", PyFloat_FromDouble(SHOULDER_DEFAULT_SIGMA)) < 0
        || PyModule_AddObject(m, "DEFAULT_FACTOR", PyFloat_FromDouble(SHOULDER_DEFAULT_FACTOR)) < 0
        || PyModule_AddObject(m, "DEFAULT_HALF_RANGE",
                              PyFloat_FromDouble(SHOULDER_DEFAULT_HALF_RANGE)) < 0
        || PyModule_AddObject(m, "WORKSPACE_TOL", PyFloat_FromDouble(SHOULDER_WORKSPACE_TOL)) < 0
        || PyModule_AddStringConstant(m, "SOURCE_SHA256", SHOULDER_SOURCE_SHA256) < 0
        || PyModule_AddIntConstant(m, "INVALID_ARGUMENT", SHOULDER_INVALID_ARGUMENT) < 0
        || PyModule_AddStringConstant(m, "VECTOR_LIBM_ISA", shoulder_vector_libm_isa()) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

/* ---- General leg model, over src/c/legmodel.c ---------------------------------
 * The model is passed as a tuple of 28 floats (m): a_1..a_4, p_1..p_4, o_1..o_4. */
#include "legmodel.h"

static int parse_legmodel(PyObject *obj, shoulder_legmodel *m)
{
    double v[28];
    Py_ssize_t k;
    if (!PyTuple_Check(obj) || PyTuple_GET_SIZE(obj) != 28) {
        PyErr_SetString(PyExc_TypeError, "model must be a tuple of 28 floats (m)");
        return -1;
    }
    for (k = 0; k < 28; ++k) {
        v[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(obj, k));
        if (v[k] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    shoulder_legmodel_init(m, v);
    return 0;
}

/* legmodel_ik(model, theta (n x 3), rho (n x 4)) and legmodel_ik_jacobian(..., jac n x 12). */
static PyObject *legmodel_ik_common(PyObject *args, int jacobian)
{
    shoulder_legmodel m;
    PyObject *mo, *in, *out;
    Py_buffer vin, vout;
    Py_ssize_t n = 0, i;
    const Py_ssize_t width = jacobian ? 12 : 4;
    if (!PyArg_ParseTuple(args, "OOO", &mo, &in, &out) || parse_legmodel(mo, &m) < 0) {
        return NULL;
    }
    if (get_buffer(in, &vin, 0, 'd', -3, &n, "theta") < 0) {
        return NULL;
    }
    if (get_buffer(out, &vout, 1, 'd', n * width, NULL, jacobian ? "jac" : "rho") < 0) {
        PyBuffer_Release(&vin);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    for (i = 0; i < n; ++i) {
        const double *th = (const double *)vin.buf + 3 * i;
        double *o = (double *)vout.buf + width * i;
        if (jacobian) {
            shoulder_legmodel_ik_jacobian(&m, th, o);
        } else {
            shoulder_legmodel_ik(&m, th, o);
        }
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&vin);
    PyBuffer_Release(&vout);
    Py_RETURN_NONE;
}

static PyObject *ckin_legmodel_ik(PyObject *self, PyObject *args)
{
    (void)self;
    return legmodel_ik_common(args, 0);
}

static PyObject *ckin_legmodel_ik_jacobian(PyObject *self, PyObject *args)
{
    (void)self;
    return legmodel_ik_common(args, 1);
}

/* legmodel_fk(model, rho (n x 4), theta0 (n x 3) or None, sigma, factor, half_range,
 *             theta (n x 3), raw_theta (n x 3), residual (n), redundancy (n), status (n, int))
 *   -> number of samples whose status is not OK. */
static PyObject *ckin_legmodel_fk(PyObject *self, PyObject *args)
{
    shoulder_legmodel m;
    PyObject *mo, *t0, *o[6], *result = NULL;
    Py_buffer v[6], v0;
    double sigma, factor, half_range;
    Py_ssize_t n = 0;
    size_t bad;
    int k, held = 0, have0 = 0;
    static const char *const names[6] = {"rho", "theta", "raw_theta", "residual",
                                         "redundancy", "status"};
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOdddOOOOO", &mo, &o[0], &t0, &sigma, &factor, &half_range,
                          &o[1], &o[2], &o[3], &o[4], &o[5])
        || parse_legmodel(mo, &m) < 0) {
        return NULL;
    }
    if (get_buffer(o[0], &v[0], 0, 'd', -4, &n, names[0]) < 0) {
        return NULL;
    }
    held = 1;
    {
        const Py_ssize_t sizes[6] = {0, 3 * n, 3 * n, n, n, n};
        for (k = 1; k < 6; ++k) {
            if (get_buffer(o[k], &v[k], 1, k == 5 ? 'i' : 'd', sizes[k], NULL, names[k]) < 0) {
                goto fail;
            }
            held = k + 1;
        }
    }
    if (t0 != Py_None) {
        if (get_buffer(t0, &v0, 0, 'd', 3 * n, NULL, "theta0") < 0) {
            goto fail;
        }
        have0 = 1;
    }
    Py_BEGIN_ALLOW_THREADS
    bad = shoulder_legmodel_fk_batch(&m, (size_t)n, (const double *)v[0].buf,
                                     have0 ? (const double *)v0.buf : NULL, sigma, factor,
                                     half_range, (double *)v[1].buf, (double *)v[2].buf,
                                     (double *)v[3].buf, (double *)v[4].buf, (int *)v[5].buf);
    Py_END_ALLOW_THREADS
    result = PyLong_FromSize_t(bad);
    if (have0) {
        PyBuffer_Release(&v0);
    }
fail:
    for (k = 0; k < held; ++k) {
        PyBuffer_Release(&v[k]);
    }
    return result;
}

/* ---- Vector libm, over src/c/vector_libm.c ------------------------------------ */

/* atan2_n(y (n), x (n), out (n)): out[i] = atan2(y[i], x[i]) (rad), C-contiguous float64;
 * out may be y or x (in place).  For tests and benchmarks of the libm floor. */
static PyObject *ckin_atan2_n(PyObject *self, PyObject *args)
{
    PyObject *yo, *xo, *oo;
    Py_buffer vy, vx, vo;
    Py_ssize_t n = 0;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOO", &yo, &xo, &oo)) {
        return NULL;
    }
    if (get_buffer(yo, &vy, 0, 'd', -1, &n, "y") < 0) {
        return NULL;
    }
    if (get_buffer(xo, &vx, 0, 'd', n, NULL, "x") < 0) {
        PyBuffer_Release(&vy);
        return NULL;
    }
    if (get_buffer(oo, &vo, 1, 'd', n, NULL, "out") < 0) {
        PyBuffer_Release(&vy);
        PyBuffer_Release(&vx);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    shoulder_atan2_n((size_t)n, (const double *)vy.buf, (const double *)vx.buf,
                     (double *)vo.buf, 1);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&vy);
    PyBuffer_Release(&vx);
    PyBuffer_Release(&vo);
    Py_RETURN_NONE;
}

/* ---- Kinetics, over src/c/dynamics.c -------------------------------------------------- */
#include "dynamics.h"

/* The three state buffers (n x 3 each, the same n), load (9) and gravity (3). */
static int dynamics_inputs(PyObject *const *objs, Py_buffer views[5], Py_ssize_t *n)
{
    static const char *const names[5] = {"theta", "theta_dot", "theta_ddot", "load",
                                         "gravity"};
    Py_ssize_t k, rows;
    for (k = 0; k < 5; ++k) {
        int bad = k < 3 ? get_buffer(objs[k], &views[k], 0, 'd', -3, &rows, names[k])
                        : get_buffer(objs[k], &views[k], 0, 'd', k == 3 ? 9 : 3, NULL,
                                     names[k]);
        if (bad == 0 && k == 0) {
            *n = rows;
        } else if (bad == 0 && k < 3 && rows != *n) {
            PyErr_Format(PyExc_ValueError, "%s must have %zd rows; got %zd", names[k], *n,
                         rows);
            PyBuffer_Release(&views[k]);
            bad = -1;
        }
        if (bad < 0) {
            while (k-- > 0) {
                PyBuffer_Release(&views[k]);
            }
            return -1;
        }
    }
    return 0;
}

static PyObject *ckin_inverse_dynamics(PyObject *self, PyObject *args)
{
    PyObject *o[6];
    Py_buffer v[5], vout;
    Py_ssize_t n = 0, k;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5])
        || dynamics_inputs(o, v, &n) < 0) {
        return NULL;
    }
    if (get_buffer(o[5], &vout, 1, 'd', 3 * n, NULL, "torque") < 0) {
        for (k = 0; k < 5; ++k) {
            PyBuffer_Release(&v[k]);
        }
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    shoulder_inverse_dynamics_batch((size_t)n, (const double *)v[0].buf,
                                    (const double *)v[1].buf, (const double *)v[2].buf,
                                    (const double *)v[3].buf, (const double *)v[4].buf,
                                    (double *)vout.buf);
    Py_END_ALLOW_THREADS
    for (k = 0; k < 5; ++k) {
        PyBuffer_Release(&v[k]);
    }
    PyBuffer_Release(&vout);
    Py_RETURN_NONE;
}

static PyObject *ckin_inverse_dynamics_forces(PyObject *self, PyObject *args)
{
    static const char *const onames[4] = {"torque", "forces", "min_norm", "direction"};
    shoulder_coefficients c;
    PyObject *co, *o[5], *out[4];
    Py_buffer v[5], vo[4];
    Py_ssize_t n = 0, k, j;
    double preload;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOdOOOO", &co, &o[0], &o[1], &o[2], &o[3], &o[4],
                          &preload, &out[0], &out[1], &out[2], &out[3])
        || parse_coefficients(co, &c) < 0 || dynamics_inputs(o, v, &n) < 0) {
        return NULL;
    }
    for (j = 0; j < 4; ++j) {
        if (get_buffer(out[j], &vo[j], 1, 'd', (j == 0 ? 3 : 4) * n, NULL, onames[j]) < 0) {
            while (j-- > 0) {
                PyBuffer_Release(&vo[j]);
            }
            for (k = 0; k < 5; ++k) {
                PyBuffer_Release(&v[k]);
            }
            return NULL;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    shoulder_inverse_dynamics_forces_batch(&c, (size_t)n, (const double *)v[0].buf,
                                           (const double *)v[1].buf, (const double *)v[2].buf,
                                           (const double *)v[3].buf, (const double *)v[4].buf,
                                           preload, (double *)vo[0].buf, (double *)vo[1].buf,
                                           (double *)vo[2].buf, (double *)vo[3].buf);
    Py_END_ALLOW_THREADS
    for (k = 0; k < 5; ++k) {
        PyBuffer_Release(&v[k]);
    }
    for (j = 0; j < 4; ++j) {
        PyBuffer_Release(&vo[j]);
    }
    Py_RETURN_NONE;
}

/* ---- General-model FK, over src/c/general_fk.c ------------------------------------------ */
#include "general_fk.h"

/* The prepared model of general_prepare: a bytes object holding one shoulder_general. */
static int read_prepared(PyObject *obj, const shoulder_general **g)
{
    if (!PyBytes_Check(obj) || PyBytes_GET_SIZE(obj) != (Py_ssize_t)sizeof(shoulder_general)) {
        PyErr_SetString(PyExc_TypeError, "prepared must be the bytes of general_prepare");
        return -1;
    }
    *g = (const shoulder_general *)(const void *)PyBytes_AS_STRING(obj);
    return 0;
}

/* general_prepare(model, steps, model_err) -> bytes (one shoulder_general). */
static PyObject *ckin_general_prepare(PyObject *self, PyObject *args)
{
    shoulder_legmodel m;
    PyObject *mo, *out;
    double model_err;
    int steps;
    (void)self;
    if (!PyArg_ParseTuple(args, "Oid", &mo, &steps, &model_err) || parse_legmodel(mo, &m) < 0) {
        return NULL;
    }
    out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(shoulder_general));
    if (out == NULL) {
        return NULL;
    }
    shoulder_general_init((shoulder_general *)(void *)PyBytes_AS_STRING(out), m.model, steps,
                          model_err);
    return out;
}

/* general_fk(prepared, rho (n x 4), theta0 (n x 3) or None, sigma, factor, half_range,
 *            out (n x 12: shoulder_fk_result), status (n, int)) -> number of samples whose
 *            status is not OK. */
static PyObject *ckin_general_fk(PyObject *self, PyObject *args)
{
    const shoulder_general *g;
    PyObject *po, *ro, *t0, *oo, *so, *result = NULL;
    Py_buffer vr, vo, vs, v0;
    double sigma, factor, half_range;
    Py_ssize_t n = 0;
    size_t bad;
    int have0 = 0;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOdddOO", &po, &ro, &t0, &sigma, &factor, &half_range, &oo,
                          &so)
        || read_prepared(po, &g) < 0) {
        return NULL;
    }
    if (get_buffer(ro, &vr, 0, 'd', -4, &n, "rho") < 0) {
        return NULL;
    }
    if (get_buffer(oo, &vo, 1, 'd', FK_RESULT_DOUBLES * n, NULL, "out") < 0) {
        goto fail_r;
    }
    if (get_buffer(so, &vs, 1, 'i', n, NULL, "status") < 0) {
        goto fail_o;
    }
    if (t0 != Py_None) {
        if (get_buffer(t0, &v0, 0, 'd', 3 * n, NULL, "theta0") < 0) {
            goto fail_s;
        }
        have0 = 1;
    }
    Py_BEGIN_ALLOW_THREADS
    bad = shoulder_general_fk_full(g, (size_t)n, (const double *)vr.buf,
                                   have0 ? (const double *)v0.buf : NULL, sigma, factor,
                                   half_range, (shoulder_fk_result *)vo.buf, (int *)vs.buf);
    Py_END_ALLOW_THREADS
    result = PyLong_FromSize_t(bad);
    if (have0) {
        PyBuffer_Release(&v0);
    }
fail_s:
    PyBuffer_Release(&vs);
fail_o:
    PyBuffer_Release(&vo);
fail_r:
    PyBuffer_Release(&vr);
    return result;
}

/* general_fk1_into(prepared, rho, sigma, factor, half_range, out) -> status: one sample, its
 * 12 result doubles (the fields of shoulder_fk_result) written to `out` (a writable
 * C-contiguous float64 buffer of 12); rho as for fk1.  Shoulder.fk's single-sample fast
 * path on a general model. */
static PyObject *ckin_general_fk1_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    const shoulder_general *g;
    double rho[4], v[3];
    Py_buffer view;
    int status;
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "general_fk1_into(prepared, rho, sigma, factor, half_range, out)");
        return NULL;
    }
    if (read_prepared(args[0], &g) < 0 || read_rho(args[1], rho) < 0
        || read_floats(args + 2, 3, v) < 0) {
        return NULL;
    }
    if (get_buffer(args[5], &view, 1, 'd', FK_RESULT_DOUBLES, NULL, "out") < 0) {
        return NULL;
    }
    shoulder_general_fk_full(g, 1, rho, NULL, v[0], v[1], v[2],
                             (shoulder_fk_result *)view.buf, &status);
    PyBuffer_Release(&view);
    return PyLong_FromLong(status);
}

/* ---- General-model FK from three legs, over src/c/general_three.c ------------------------ */
#include "general_three.h"

/* shoulder_three_result is 39 doubles with no padding: Python passes an (n, 39) array. */
#define THREE_RESULT_DOUBLES 39
typedef char three_result_is_39_doubles[sizeof(shoulder_three_result)
                                        == THREE_RESULT_DOUBLES * sizeof(double) ? 1 : -1];

/* fk_three_full(model (28) or None, coefficients (7), rho (n x 4), excluded_leg, theta0
 *               (n x 3) or None, theta0_tol, sigma, factor, half_range, out (n x 39),
 *               status (n, int)) -> number of samples whose status is not OK.
 *   model None: the eq 8 model of the coefficients (shoulder_fk_three_full_batch); else the
 *   general model (shoulder_general_three_batch) whose seed model is the coefficients given
 *   (the Python model's nearest_coefficients, so that both backends seed alike). */
static PyObject *ckin_fk_three_full(PyObject *self, PyObject *args)
{
    shoulder_legmodel m;
    PyObject *mo, *co, *ro, *t0, *oo, *so, *result = NULL;
    Py_buffer vr, vo, vs, v0;
    double theta0_tol, sigma, factor, half_range;
    Py_ssize_t n = 0, k;
    size_t bad;
    int excluded, have0 = 0, general;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOiOddddOO", &mo, &co, &ro, &excluded, &t0, &theta0_tol,
                          &sigma, &factor, &half_range, &oo, &so)
        || parse_coefficients(co, &m.seed) < 0) {
        return NULL;
    }
    general = mo != Py_None;
    if (general && (!PyTuple_Check(mo) || PyTuple_GET_SIZE(mo) != 28)) {
        PyErr_SetString(PyExc_TypeError, "model must be a tuple of 28 floats (m)");
        return NULL;
    }
    for (k = 0; general && k < 28; ++k) {
        m.model[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(mo, k));
        if (m.model[k] == -1.0 && PyErr_Occurred()) {
            return NULL;
        }
    }
    if (excluded < 0 || excluded > 3) {
        PyErr_Format(PyExc_ValueError, "excluded_leg must be 0..3; got %d", excluded);
        return NULL;
    }
    if (get_buffer(ro, &vr, 0, 'd', -4, &n, "rho") < 0) {
        return NULL;
    }
    if (get_buffer(oo, &vo, 1, 'd', THREE_RESULT_DOUBLES * n, NULL, "out") < 0) {
        goto fail_r;
    }
    if (get_buffer(so, &vs, 1, 'i', n, NULL, "status") < 0) {
        goto fail_o;
    }
    if (t0 != Py_None) {
        if (get_buffer(t0, &v0, 0, 'd', 3 * n, NULL, "theta0") < 0) {
            goto fail_s;
        }
        have0 = 1;
    }
    Py_BEGIN_ALLOW_THREADS
    if (general) {
        bad = shoulder_general_three_batch(&m, (size_t)n, (const double *)vr.buf, excluded,
                                           have0 ? (const double *)v0.buf : NULL, theta0_tol,
                                           sigma, factor, half_range,
                                           (shoulder_three_result *)vo.buf, (int *)vs.buf);
    } else {
        bad = shoulder_fk_three_full_batch(&m.seed, (size_t)n, (const double *)vr.buf,
                                           excluded, have0 ? (const double *)v0.buf : NULL,
                                           theta0_tol, sigma, factor, half_range,
                                           (shoulder_three_result *)vo.buf, (int *)vs.buf);
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromSize_t(bad);
    if (have0) {
        PyBuffer_Release(&v0);
    }
fail_s:
    PyBuffer_Release(&vs);
fail_o:
    PyBuffer_Release(&vo);
fail_r:
    PyBuffer_Release(&vr);
    return result;
}

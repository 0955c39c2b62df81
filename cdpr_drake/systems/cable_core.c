/* cable_core: the per-derivative arithmetic of CablePlant and Winches in C
 * (speed).
 *
 * The scalar Python in plant.py (CablePlant._dynamics) and winches.py is the
 * reference: every formula here is the same, in the same order of operations,
 * so that the two paths agree to rounding (bit for bit where the compiler
 * does not fuse multiply-adds). Only the CPython C API is used: the numpy
 * arrays are read and written through the buffer protocol, so no numpy
 * headers are needed at build time.
 *
 * Speed: the functions take their arguments by METH_FASTCALL (no argument
 * tuple), write into buffers the caller preallocated (no Python object is
 * created per call), and the robot's constants arrive packed in one float64
 * array (one buffer request instead of dozens of attribute look-ups).
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <string.h>

/* The layout of the packed robot constants (plant.pack_robot builds it):
 *   [0]        m, the number of cables
 *   [1]        mass, kg
 *   [2:5]      p_PScm, the CoM in P
 *   [5:14]     I_Scm_P, row-major
 *   [14:23]    its inverse, row-major
 *   [23:26]    gravity in W
 *   [26 + 8i:] cable i: A_i (3, in W), B_i (3, in P), EA_i, c_i
 * Keep in step with PARAMS_HEADER and pack_robot in plant.py. */
#define HEADER 26
#define PER_CABLE 8
#define NUM_STATES 13

static int
is_float64(const Py_buffer *view)
{
    const char *f = view->format;
    if (view->itemsize != 8) {
        return 0;
    }
    if (f == NULL) { /* unsigned bytes by the protocol's convention */
        return 0;
    }
    if (f[0] == '@' || f[0] == '=' || f[0] == '<') {
        f++;
    }
    return f[0] == 'd' && f[1] == '\0';
}

/* A C-contiguous float64 buffer of exactly n items (n < 0: any length). */
static int
get_vector(PyObject *obj, Py_buffer *view, Py_ssize_t n, int writable,
           const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    if (writable) {
        flags |= PyBUF_WRITABLE;
    }
    if (PyObject_GetBuffer(obj, view, flags) != 0) {
        return -1;
    }
    if (!is_float64(view)) {
        PyErr_Format(PyExc_TypeError, "%s: expected a float64 array", what);
        PyBuffer_Release(view);
        return -1;
    }
    if (n >= 0 && view->len != n * 8) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd numbers, got %zd", what,
                     n, view->len / 8);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The plant: CablePlant._dynamics. Writes the 13 derivatives into xdot when
 * xdot is not NULL, the m tensions into tension when that is not NULL. */
static void
plant(const double *P, Py_ssize_t m, const double *x, const double *l,
      double *xdot, double *tension)
{
    double qw = x[0], qx = x[1], qy = x[2], qz = x[3];
    const double px = x[4], py = x[5], pz = x[6];
    const double wx = x[7], wy = x[8], wz = x[9];
    const double vx = x[10], vy = x[11], vz = x[12];
    const double n = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    qw = qw * n;
    qx = qx * n;
    qy = qy * n;
    qz = qz * n;
    /* R_WP from the unit quaternion. */
    const double r00 = 1 - 2 * (qy * qy + qz * qz);
    const double r01 = 2 * (qx * qy - qz * qw);
    const double r02 = 2 * (qx * qz + qy * qw);
    const double r10 = 2 * (qx * qy + qz * qw);
    const double r11 = 1 - 2 * (qx * qx + qz * qz);
    const double r12 = 2 * (qy * qz - qx * qw);
    const double r20 = 2 * (qx * qz - qy * qw);
    const double r21 = 2 * (qy * qz + qx * qw);
    const double r22 = 1 - 2 * (qx * qx + qy * qy);
    /* From P's origin to the CoM, in W. */
    const double *com = P + 2;
    const double cx = r00 * com[0] + r01 * com[1] + r02 * com[2];
    const double cy = r10 * com[0] + r11 * com[1] + r12 * com[2];
    const double cz = r20 * com[0] + r21 * com[1] + r22 * com[2];

    double fx = 0.0, fy = 0.0, fz = 0.0; /* net cable force */
    double tx = 0.0, ty = 0.0, tz = 0.0; /* net cable torque about the CoM */
    for (Py_ssize_t i = 0; i < m; i++) {
        const double *k = P + HEADER + PER_CABLE * i;
        const double ax = k[0], ay = k[1], az = k[2];
        const double bx = k[3], by = k[4], bz = k[5];
        const double EA = k[6], c = k[7];
        const double li = l[i];
        const double rx = r00 * bx + r01 * by + r02 * bz; /* p_PBi in W */
        const double ry = r10 * bx + r11 * by + r12 * bz;
        const double rz = r20 * bx + r21 * by + r22 * bz;
        const double dx = px + rx - ax;
        const double dy = py + ry - ay;
        const double dz = pz + rz - az;
        const double d = sqrt(dx * dx + dy * dy + dz * dz);
        /* Written as "taut" rather than "d <= li → slack" so that a NaN
         * length takes the same branch as in Python (NaN <= x is false). */
        if (!(d <= li)) {
            const double ux = dx / d, uy = dy / d, uz = dz / d;
            /* ḋ = u · v_WBi, with v_WBi = v + ω × r. */
            const double d_dot = ux * (vx + wy * rz - wz * ry) +
                                 uy * (vy + wz * rx - wx * rz) +
                                 uz * (vz + wx * ry - wy * rx);
            const double tau = EA / li * (d - li) + c * d_dot;
            if (!(tau <= 0.0)) { /* damping may not make a cable push */
                if (tension) {
                    tension[i] = tau;
                }
                const double gx = -tau * ux, gy = -tau * uy, gz = -tau * uz;
                fx += gx;
                fy += gy;
                fz += gz;
                const double ex = rx - cx, ey = ry - cy, ez = rz - cz;
                tx += ey * gz - ez * gy;
                ty += ez * gx - ex * gz;
                tz += ex * gy - ey * gx;
                continue;
            }
        }
        if (tension) {
            tension[i] = 0.0;
        }
    }
    if (!xdot) {
        return;
    }

    /* Euler's equation in P: I ω̇ = τ − ω × I ω. */
    const double *I = P + 5, *Iinv = P + 14;
    const double ox = r00 * wx + r10 * wy + r20 * wz; /* ω in P */
    const double oy = r01 * wx + r11 * wy + r21 * wz;
    const double oz = r02 * wx + r12 * wy + r22 * wz;
    const double hx = I[0] * ox + I[1] * oy + I[2] * oz;
    const double hy = I[3] * ox + I[4] * oy + I[5] * oz;
    const double hz = I[6] * ox + I[7] * oy + I[8] * oz;
    const double mx = r00 * tx + r10 * ty + r20 * tz - (oy * hz - oz * hy);
    const double my = r01 * tx + r11 * ty + r21 * tz - (oz * hx - ox * hz);
    const double mz = r02 * tx + r12 * ty + r22 * tz - (ox * hy - oy * hx);
    const double ax_ = Iinv[0] * mx + Iinv[1] * my + Iinv[2] * mz;
    const double ay_ = Iinv[3] * mx + Iinv[4] * my + Iinv[5] * mz;
    const double az_ = Iinv[6] * mx + Iinv[7] * my + Iinv[8] * mz;
    const double alx = r00 * ax_ + r01 * ay_ + r02 * az_; /* ω̇ in W */
    const double aly = r10 * ax_ + r11 * ay_ + r12 * az_;
    const double alz = r20 * ax_ + r21 * ay_ + r22 * az_;

    /* Newton at the CoM, then back to P's origin:
     * a_Po = a_cm − ω̇ × c − ω × (ω × c). */
    const double inv_m = 1.0 / P[1];
    const double *g = P + 23;
    const double acx = fx * inv_m + g[0];
    const double acy = fy * inv_m + g[1];
    const double acz = fz * inv_m + g[2];
    const double wcx = wy * cz - wz * cy;
    const double wcy = wz * cx - wx * cz;
    const double wcz = wx * cy - wy * cx;

    /* q̇ = ½ [0; ω_W] ⊗ q for an angular velocity expressed in W. */
    xdot[0] = -0.5 * (wx * qx + wy * qy + wz * qz);
    xdot[1] = 0.5 * (wx * qw + wy * qz - wz * qy);
    xdot[2] = 0.5 * (wy * qw + wz * qx - wx * qz);
    xdot[3] = 0.5 * (wz * qw + wx * qy - wy * qx);
    xdot[4] = vx;
    xdot[5] = vy;
    xdot[6] = vz;
    xdot[7] = alx;
    xdot[8] = aly;
    xdot[9] = alz;
    xdot[10] = acx - (aly * cz - alz * cy) - (wy * wcz - wz * wcy);
    xdot[11] = acy - (alz * cx - alx * cz) - (wz * wcx - wx * wcz);
    xdot[12] = acz - (alx * cy - aly * cx) - (wx * wcy - wy * wcx);
}

/* Reads the packed constants; returns m, or -1 with an exception set. */
static Py_ssize_t
get_params(PyObject *obj, Py_buffer *view)
{
    if (get_vector(obj, view, -1, 0, "params") != 0) {
        return -1;
    }
    const Py_ssize_t len = view->len / 8;
    const double *P = (const double *)view->buf;
    const double mf = len > 0 ? P[0] : -1.0;
    /* The range check first: casting a NaN or huge double is undefined. */
    const Py_ssize_t m = (mf >= 0.0 && mf <= 1e6) ? (Py_ssize_t)mf : -1;
    if (len < HEADER || m < 0 || (double)m != mf || len != HEADER + PER_CABLE * m) {
        PyErr_SetString(PyExc_ValueError,
                        "params: not a packed robot (see plant.pack_robot)");
        PyBuffer_Release(view);
        return -1;
    }
    return m;
}

PyDoc_STRVAR(plant_doc,
             "plant(params, x, l, xdot, tension) -> None\n\n"
             "CablePlant's derivative: writes the 13 state derivatives for\n"
             "state x (13) and unstretched lengths l (m) into xdot, and the m\n"
             "cable tensions into tension. Either output may be None.\n"
             "params is plant.pack_robot(...). All arrays are float64 and\n"
             "C-contiguous.");

static PyObject *
core_plant(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError,
                        "plant(params, x, l, xdot, tension): 5 arguments");
        return NULL;
    }
    Py_buffer vp, vx, vl, vd, vt;
    const int want_xdot = args[3] != Py_None, want_tension = args[4] != Py_None;
    const Py_ssize_t m = get_params(args[0], &vp);
    if (m < 0) {
        return NULL;
    }
    if (get_vector(args[1], &vx, NUM_STATES, 0, "x") != 0) {
        goto fail_p;
    }
    if (get_vector(args[2], &vl, m, 0, "l") != 0) {
        goto fail_x;
    }
    if (want_xdot && get_vector(args[3], &vd, NUM_STATES, 1, "xdot") != 0) {
        goto fail_l;
    }
    if (want_tension && get_vector(args[4], &vt, m, 1, "tension") != 0) {
        goto fail_d;
    }
    plant((const double *)vp.buf, m, (const double *)vx.buf,
          (const double *)vl.buf, want_xdot ? (double *)vd.buf : NULL,
          want_tension ? (double *)vt.buf : NULL);
    if (want_tension) {
        PyBuffer_Release(&vt);
    }
    if (want_xdot) {
        PyBuffer_Release(&vd);
    }
    PyBuffer_Release(&vl);
    PyBuffer_Release(&vx);
    PyBuffer_Release(&vp);
    Py_RETURN_NONE;

fail_d:
    if (want_xdot) {
        PyBuffer_Release(&vd);
    }
fail_l:
    PyBuffer_Release(&vl);
fail_x:
    PyBuffer_Release(&vx);
fail_p:
    PyBuffer_Release(&vp);
    return NULL;
}

/* The same clip as winches.py, `hi if c > hi else -hi if c < -hi else c`:
 * comparisons with NaN are false in C as in Python, so NaN stays NaN. */
static inline double
clip(double c, double hi)
{
    return c > hi ? hi : (c < -hi ? -hi : c);
}

PyDoc_STRVAR(winches_doc,
             "winches(command, x, xdot, v_max, a_max, T) -> None\n\n"
             "Winches' derivative for commanded velocities command (m).\n"
             "T > 0: x = [l; l_dot] (2m), xdot (2m) = [l_dot; clip((u -\n"
             "l_dot) / T, +-a_max)]. T = 0: x is not read (None is fine) and\n"
             "xdot (m) = u. u = clip(command, +-v_max) in both.");

static PyObject *
core_winches(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "winches(command, x, xdot, v_max, a_max, T): 6 arguments");
        return NULL;
    }
    const double v_max = PyFloat_AsDouble(args[3]);
    const double a_max = PyFloat_AsDouble(args[4]);
    const double T = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Py_buffer vc, vx, vd;
    if (get_vector(args[0], &vc, -1, 0, "command") != 0) {
        return NULL;
    }
    const Py_ssize_t m = vc.len / 8;
    const double *command = (const double *)vc.buf;
    if (T > 0) {
        if (get_vector(args[1], &vx, 2 * m, 0, "x") != 0) {
            PyBuffer_Release(&vc);
            return NULL;
        }
        if (get_vector(args[2], &vd, 2 * m, 1, "xdot") != 0) {
            PyBuffer_Release(&vx);
            PyBuffer_Release(&vc);
            return NULL;
        }
        const double *ldot = (const double *)vx.buf + m;
        double *out = (double *)vd.buf;
        for (Py_ssize_t i = 0; i < m; i++) {
            const double vi = ldot[i];
            out[i] = vi;
            out[m + i] = clip((clip(command[i], v_max) - vi) / T, a_max);
        }
        PyBuffer_Release(&vd);
        PyBuffer_Release(&vx);
    }
    else {
        if (get_vector(args[2], &vd, m, 1, "xdot") != 0) {
            PyBuffer_Release(&vc);
            return NULL;
        }
        double *out = (double *)vd.buf;
        for (Py_ssize_t i = 0; i < m; i++) {
            out[i] = clip(command[i], v_max);
        }
        PyBuffer_Release(&vd);
    }
    PyBuffer_Release(&vc);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"plant", (PyCFunction)(void (*)(void))core_plant, METH_FASTCALL, plant_doc},
    {"winches", (PyCFunction)(void (*)(void))core_winches, METH_FASTCALL,
     winches_doc},
    {NULL, NULL, 0, NULL},
};

/* Bumped whenever a signature or the params layout changes: plant.py uses
 * the module only if its VERSION is the one it was written for, so a stale
 * build left in the tree falls back to Python instead of misreading. */
#define CORE_VERSION 1

static int
exec_module(PyObject *mod)
{
    return PyModule_AddIntConstant(mod, "VERSION", CORE_VERSION);
}

static PyModuleDef_Slot slots[] = {
    {Py_mod_exec, (void *)exec_module},
#if PY_VERSION_HEX >= 0x030C0000
    {Py_mod_multiple_interpreters, Py_MOD_PER_INTERPRETER_GIL_SUPPORTED},
#endif
#if PY_VERSION_HEX >= 0x030D0000
    {Py_mod_gil, Py_MOD_GIL_NOT_USED},
#endif
    {0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "cdpr_drake.systems.cable_core",
    .m_doc = "The compiled derivatives of CablePlant and Winches; "
             "plant.py and winches.py hold the Python reference.",
    .m_size = 0,
    .m_methods = methods,
    .m_slots = slots,
};

PyMODINIT_FUNC
PyInit_cable_core(void)
{
    return PyModuleDef_Init(&module);
}

/* cable_core: the per-derivative arithmetic of CablePlant and Winches in C
 * (speed), and the controller's, one call per block and control period (at
 * the end of the file).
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
/* The platform's pose from the state x: the unit quaternion, R_WP from it
 * (row-major) and the vector from P's origin to the CoM, in W. Both plant
 * laws start from it. */
typedef struct {
    double qw, qx, qy, qz;
    double r[9];
    double c[3];
} pose_t;

static inline pose_t
platform_pose(const double *P, const double *x)
{
    pose_t s;
    double qw = x[0], qx = x[1], qy = x[2], qz = x[3];
    const double n = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    qw = qw * n;
    qx = qx * n;
    qy = qy * n;
    qz = qz * n;
    s.qw = qw, s.qx = qx, s.qy = qy, s.qz = qz;
    double *r = s.r;
    r[0] = 1 - 2 * (qy * qy + qz * qz);
    r[1] = 2 * (qx * qy - qz * qw);
    r[2] = 2 * (qx * qz + qy * qw);
    r[3] = 2 * (qx * qy + qz * qw);
    r[4] = 1 - 2 * (qx * qx + qz * qz);
    r[5] = 2 * (qy * qz - qx * qw);
    r[6] = 2 * (qx * qz - qy * qw);
    r[7] = 2 * (qy * qz + qx * qw);
    r[8] = 1 - 2 * (qx * qx + qy * qy);
    const double *com = P + 2;
    s.c[0] = r[0] * com[0] + r[1] * com[1] + r[2] * com[2];
    s.c[1] = r[3] * com[0] + r[4] * com[1] + r[5] * com[2];
    s.c[2] = r[6] * com[0] + r[7] * com[1] + r[8] * com[2];
    return s;
}

/* The rigid body's 13 state derivatives from the net cable force f and
 * torque t about the CoM (W): both plant laws end with it. */
static inline void
rigid_body(const double *P, const double *x, const pose_t *s, double fx,
           double fy, double fz, double tx, double ty, double tz, double *xdot)
{
    const double qw = s->qw, qx = s->qx, qy = s->qy, qz = s->qz;
    const double r00 = s->r[0], r01 = s->r[1], r02 = s->r[2];
    const double r10 = s->r[3], r11 = s->r[4], r12 = s->r[5];
    const double r20 = s->r[6], r21 = s->r[7], r22 = s->r[8];
    const double cx = s->c[0], cy = s->c[1], cz = s->c[2];
    const double wx = x[7], wy = x[8], wz = x[9];
    const double vx = x[10], vy = x[11], vz = x[12];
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

static void
plant(const double *P, Py_ssize_t m, const double *x, const double *l,
      double *xdot, double *tension)
{
    const double px = x[4], py = x[5], pz = x[6];
    const double wx = x[7], wy = x[8], wz = x[9];
    const double vx = x[10], vy = x[11], vz = x[12];
    const pose_t s = platform_pose(P, x);
    const double r00 = s.r[0], r01 = s.r[1], r02 = s.r[2];
    const double r10 = s.r[3], r11 = s.r[4], r12 = s.r[5];
    const double r20 = s.r[6], r21 = s.r[7], r22 = s.r[8];
    const double cx = s.c[0], cy = s.c[1], cz = s.c[2];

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
    rigid_body(P, x, &s, fx, fy, fz, tx, ty, tz, xdot);
}

/* Reads the packed constants; returns m, or -1 with an exception set. */
static Py_ssize_t
get_params(PyObject *obj, Py_buffer *view, Py_ssize_t per_cable,
           const char *message)
{
    if (get_vector(obj, view, -1, 0, "params") != 0) {
        return -1;
    }
    const Py_ssize_t len = view->len / 8;
    const double *P = (const double *)view->buf;
    const double mf = len > 0 ? P[0] : -1.0;
    /* The range check first: casting a NaN or huge double is undefined. */
    const Py_ssize_t m = (mf >= 0.0 && mf <= 1e6) ? (Py_ssize_t)mf : -1;
    if (len < HEADER || m < 0 || (double)m != mf || len != HEADER + per_cable * m) {
        PyErr_SetString(PyExc_ValueError, message);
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
    const Py_ssize_t m =
        get_params(args[0], &vp, PER_CABLE,
                   "params: not a packed robot (see plant.pack_robot)");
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

/* --- The robot as built (plant.py's _dynamics_real) -------------------------
 *
 * Swivel pulleys (model/pulleys.py: pulley_exit), heavy elastic cables
 * (model/catenary.py: solve_span and its helpers) and the drums'
 * calibration. Each function below repeats its Python reference formula
 * for formula, in the same order, so that the two agree to rounding.
 *
 * The packed constants (plant.pack_real_robot): the HEADER of pack_robot,
 * then per cable [F_i (3, W), B_i (3, P), EA_i, c_i, r_i, e_i (3), w_i,
 * drum_scale_i, length_offset_i, 0]. Keep in step with PER_CABLE_REAL. */
#define PER_CABLE_REAL 16

/* catenary.py's constants. */
#define TOLERANCE_PER_M 1e-12
#define STALL_FACTOR 10.0
#define FAST_ITERATIONS 30
#define FAST_HALVINGS 12
#define MAX_ITERATIONS 60
#define VERTICAL_SPAN_M 1e-12
/* pulleys.py's WRAP_LIMIT, 3π/2 */
#define WRAP_LIMIT (1.5 * M_PI)

static void
normal_to(const double *e, double *n)
{
    const double ex = e[0], ey = e[1], ez = e[2];
    const double ax = fabs(ex), ay = fabs(ey), az = fabs(ez);
    double nx, ny, nz;
    if (ax <= ay && ax <= az) {
        nx = 0.0, ny = ez, nz = -ey;
    }
    else if (ay <= az) {
        nx = -ez, ny = 0.0, nz = ex;
    }
    else {
        nx = ey, ny = -ex, nz = 0.0;
    }
    const double k = sqrt(nx * nx + ny * ny + nz * nz);
    n[0] = nx / k;
    n[1] = ny / k;
    n[2] = nz / k;
}

/* pulleys.pulley_exit: C into out[0:3], returns β. */
static double
pulley_exit(const double *F, const double *e, double r, double Bx, double By,
            double Bz, double *out)
{
    const double fx = F[0], fy = F[1], fz = F[2];
    const double ex = e[0], ey = e[1], ez = e[2];
    if (r == 0.0) {
        out[0] = fx;
        out[1] = fy;
        out[2] = fz;
        return 0.0;
    }
    const double gx = Bx - fx, gy = By - fy, gz = Bz - fz;
    const double ge = gx * ex + gy * ey + gz * ez;
    const double nx = gx - ge * ex, ny = gy - ge * ey, nz = gz - ge * ez;
    double n = sqrt(nx * nx + ny * ny + nz * nz);
    double u[3];
    if (n > 0.0) {
        u[0] = nx / n;
        u[1] = ny / n;
        u[2] = nz / n;
    }
    else {
        normal_to(e, u);
        n = 0.0;
    }
    const double b_u = n - r, b_e = ge;
    const double d = sqrt(b_u * b_u + b_e * b_e);
    const double rho = d > r ? r / d : 1.0;
    const double s = sqrt(1.0 - rho * rho);
    const double c_u = rho * (rho * b_u - s * b_e);
    const double c_e = rho * (rho * b_e + s * b_u);
    double beta = M_PI - atan2(c_e, c_u);
    if (beta > WRAP_LIMIT) {
        beta -= 2.0 * M_PI;
    }
    const double cu = c_u + r;
    out[0] = fx + cu * u[0] + c_e * ex;
    out[1] = fy + cu * u[1] + c_e * ey;
    out[2] = fz + cu * u[2] + c_e * ez;
    return beta;
}

typedef struct {
    double H, V, L;
    int iterations;
} span_t;

/* The span's data: what _residual's closures read. */
typedef struct {
    double h, v, l, EA, w, arc;
} span_problem;

static inline double
norm2(double a, double b)
{
    return sqrt(a * a + b * b);
}

/* catenary._span_length: L, and dL/dT_C into *dL_dT. */
static inline double
span_length(double l, double arc, double T_C, double EA, double *dL_dT)
{
    if (arc == 0.0) {
        *dL_dT = 0.0;
        return l;
    }
    const double c = 1.0 / (1.0 + T_C / EA);
    *dL_dT = arc * c * c / EA;
    return l - arc * c;
}

/* catenary._residual: r[2] and, if J is not NULL, J[4]. */
static void
residual(double H, double V, const span_problem *p, double *r, double *J)
{
    const double h = p->h, v = p->v, l = p->l, EA = p->EA, w = p->w;
    const double arc = p->arc;
    const double T_C = sqrt(H * H + V * V);
    double dL_dT;
    const double L = span_length(l, arc, T_C, EA, &dL_dT);
    /* catenary._integrals */
    const double V_B = V + w * L;
    const double Ta = sqrt(H * H + V * V);
    const double T_B = sqrt(H * H + V_B * V_B);
    const double P = L * (V + V_B) / (Ta + T_B);
    const double S = P / (Ta * T_B);
    double G, Q;
    if (V * V_B > 0.0) {
        const double k = (V + V_B) / (V_B * Ta + V * T_B);
        const double q = w * L * k;
        G = L * k * (q != 0.0 ? asinh(q) / q : 1.0);
        Q = H * H * L * k / (Ta * T_B);
    }
    else {
        G = (asinh(V_B / H) - asinh(V / H)) / w;
        Q = (V_B / T_B - V / Ta) / w;
    }
    const double x = H * L / EA + H * G;
    const double z = (V * L + 0.5 * w * L * L) / EA + P;
    r[0] = x - h;
    r[1] = z - v;
    if (!J) {
        return;
    }
    const double j11 = L / EA + G - Q;
    const double j12 = -H * S;
    const double j22 = L / EA + Q;
    if (dL_dT != 0.0) {
        const double x_L = H / EA + H / T_B;
        const double z_L = V_B / EA + V_B / T_B;
        const double L_H = dL_dT * H / T_C, L_V = dL_dT * V / T_C;
        J[0] = j11 + x_L * L_H;
        J[1] = j12 + x_L * L_V;
        J[2] = j12 + z_L * L_H;
        J[3] = j22 + z_L * L_V;
        return;
    }
    J[0] = j11;
    J[1] = j12;
    J[2] = j12;
    J[3] = j22;
}

/* catenary.cold_guess */
static void
cold_guess(double h, double v, double L, double EA, double w, double *H,
           double *V)
{
    const double chord = sqrt(h * h + v * v);
    if (chord > L && isfinite(EA)) {
        const double T = EA * (chord - L) / L;
        const double a = T * h / chord, b = 1e-9 * (T + w * L);
        *H = b > a ? b : a; /* Python's max(a, b) */
        *V = T * v / chord - 0.5 * w * L;
        return;
    }
    double lam;
    if (L * L - v * v > h * h * (1.0 + 1e-12)) {
        lam = sqrt(3.0 * ((L * L - v * v) / (h * h) - 1.0));
    }
    else {
        lam = 0.2;
    }
    lam = lam < 700.0 ? lam : 700.0;
    *H = w * h / (2.0 * lam);
    *V = 0.5 * w * (v / tanh(lam) - L);
}

/* catenary._safeguarded_newton, f writing (value, slope). */
typedef void (*scalar_fn)(double t, void *ctx, double *value, double *slope);

static double
safeguarded_newton(scalar_fn f, void *ctx, double t, double step, double tol,
                   int *iterations, int *ok)
{
    double value, slope, dummy;
    f(t, ctx, &value, &slope);
    double lo = t, hi = t, f_lo = value, f_hi = value;
    int n = 0;
    while (f_lo > 0.0 && n < 200) {
        const double lo_new = lo - step * ldexp(1.0, n);
        hi = lo;
        f_hi = f_lo;
        lo = lo_new;
        f(lo, ctx, &f_lo, &dummy);
        n++;
    }
    while (f_hi < 0.0 && n < 400) {
        const double hi_new = hi + step * ldexp(1.0, n);
        lo = hi;
        f_lo = f_hi;
        hi = hi_new;
        f(hi, ctx, &f_hi, &dummy);
        n++;
    }
    if (!(f_lo <= 0.0 && 0.0 <= f_hi)) {
        *iterations = n;
        *ok = 0;
        return t;
    }
    if (!(lo <= t && t <= hi)) {
        t = 0.5 * (lo + hi);
        f(t, ctx, &value, &slope);
    }
    for (int i = 0; i < 4 * MAX_ITERATIONS; i++) {
        if (fabs(value) <= tol) {
            *iterations = n + i;
            *ok = 1;
            return t;
        }
        if (value > 0.0) {
            hi = t;
        }
        else {
            lo = t;
        }
        const double t_new = slope > 0.0 ? t - value / slope : 0.5 * (lo + hi);
        t = (lo < t_new && t_new < hi) ? t_new : 0.5 * (lo + hi);
        f(t, ctx, &value, &slope);
        if (hi - lo <= 1e-15 * (fabs(lo) + fabs(hi))) {
            *iterations = n + i;
            *ok = fabs(value) <= tol;
            return t;
        }
    }
    *iterations = n + 4 * MAX_ITERATIONS;
    *ok = 0;
    return t;
}

/* _nested_solve's closures. */
typedef struct {
    const span_problem *p;
    double H; /* z_of_V's H_ */
    double V; /* state["V"] */
    double tol;
    long iterations;
} nested_ctx;

static void
inner_f(double V, void *ctx, double *value, double *slope)
{
    nested_ctx *c = (nested_ctx *)ctx;
    double r[2], J[4];
    residual(c->H, V, c->p, r, J);
    *value = r[1];
    *slope = J[3];
}

static void
outer_g(double eta, void *ctx, double *value, double *slope)
{
    nested_ctx *c = (nested_ctx *)ctx;
    const double H = exp(eta);
    c->H = H;
    int n, ok;
    const double V = safeguarded_newton(inner_f, c, c->V, 1.0 + fabs(c->V),
                                        0.1 * c->tol, &n, &ok);
    c->V = V;
    c->iterations += n;
    double r[2], J[4];
    residual(H, V, c->p, r, J);
    const double dx_dH = J[0] - J[1] * J[2] / J[3];
    *value = r[0];
    *slope = H * dx_dH;
}

static span_t
nested_solve(double H, double V, const span_problem *p, double tol, int spent)
{
    nested_ctx c = {p, H, V, tol, spent};
    int n, ok;
    const double eta = safeguarded_newton(outer_g, &c, log(H), 1.0, tol, &n, &ok);
    double g_value, g_slope; /* V_C at the root's H, as the Python reference */
    outer_g(eta, &c, &g_value, &g_slope);
    H = exp(eta);
    V = c.V;
    double r[2];
    residual(H, V, p, r, NULL);
    ok = ok && norm2(r[0], r[1]) <= 10.0 * tol;
    double dummy;
    span_t s = {H, V, span_length(p->l, p->arc, norm2(H, V), p->EA, &dummy),
                ok ? (int)(c.iterations + n) : -1};
    return s;
}

/* catenary.vertical_span's f */
static void
vertical_f(const span_problem *p, double V, double *r, double *slope, double *L)
{
    const double l = p->l, arc = p->arc, EA = p->EA, w = p->w, v = p->v;
    double dL_dT;
    const double Lv = span_length(l, arc, fabs(V), EA, &dL_dT);
    const double V_B = V + w * Lv;
    double P, dP_dV, dP_dL;
    if (V >= 0.0) {
        P = Lv, dP_dV = 0.0, dP_dL = 1.0;
    }
    else if (V_B <= 0.0) {
        P = -Lv, dP_dV = 0.0, dP_dL = -1.0;
    }
    else {
        P = (V + V_B) / w, dP_dV = 2.0 / w, dP_dL = 1.0;
    }
    const double z = (V * Lv + 0.5 * w * Lv * Lv) / EA + P;
    const double dz_dL = V_B / EA + dP_dL;
    const double dL_dV = dL_dT * (V > 0.0 ? 1.0 : -1.0);
    *r = z - v;
    *slope = Lv / EA + dP_dV + dz_dL * dL_dV;
    *L = Lv;
}

/* catenary.chord_stiffness */
static double
chord_stiffness(const span_problem *p, double H, double V)
{
    if (p->h <= VERTICAL_SPAN_M) {
        double r, slope, L;
        vertical_f(p, V, &r, &slope, &L);
        return slope > 0.0 ? 1.0 / slope : 0.0;
    }
    double res[2], J[4];
    residual(H, V, p, res, J);
    const double a = J[0], b = J[1], c = J[2], d = J[3];
    const double det = a * d - b * c;
    if (!(det > 0.0 && isfinite(det))) {
        return 0.0;
    }
    const double chord = sqrt(p->h * p->h + p->v * p->v);
    const double ux = p->h / chord, uz = p->v / chord;
    return (ux * ux * d - ux * uz * (b + c) + uz * uz * a) / det;
}

static span_t
vertical_span(const span_problem *p)
{
    const double l = p->l, EA = p->EA, w = p->w, v = p->v;
    const double tol = TOLERANCE_PER_M * (1.0 + l);
    const double scale =
        w * l + (isfinite(EA) ? EA * fabs(fabs(v) - l) / l : 1.0) + 1.0;
    double lo = -scale, hi = scale, r, slope, L;
    for (int k = 0; k < 100; k++) {
        vertical_f(p, lo, &r, &slope, &L);
        if (!(r > 0.0)) {
            break;
        }
        lo *= 4.0;
    }
    for (int k = 0; k < 100; k++) {
        vertical_f(p, hi, &r, &slope, &L);
        if (!(r < 0.0)) {
            break;
        }
        hi *= 4.0;
    }
    double V = 0.5 * (lo + hi);
    for (int i = 0; i < 4 * MAX_ITERATIONS; i++) {
        vertical_f(p, V, &r, &slope, &L);
        if (fabs(r) <= tol) {
            span_t s = {0.0, V, L, i};
            return s;
        }
        if (r > 0.0) {
            hi = V;
        }
        else {
            lo = V;
        }
        const double step = slope > 0.0 ? V - r / slope : 0.5 * (lo + hi);
        V = (lo < step && step < hi) ? step : 0.5 * (lo + hi);
    }
    vertical_f(p, V, &r, &slope, &L);
    span_t s = {0.0, V, L, -1};
    return s;
}

/* catenary.solve_span */
static span_t
solve_span(const span_problem *p, double gH, double gV)
{
    if (p->h <= VERTICAL_SPAN_M) {
        return vertical_span(p);
    }
    const double l = p->l, arc = p->arc, EA = p->EA;
    const double tol = TOLERANCE_PER_M * (1.0 + l);
    double H, V, dummy;
    if (gH > 0.0 && isfinite(gV)) {
        H = gH, V = gV;
    }
    else {
        cold_guess(p->h, p->v, span_length(l, arc, 0.0, EA, &dummy), EA, p->w,
                   &H, &V);
    }
    double res[2], J[4];
    residual(H, V, p, res, J);
    double nrm = norm2(res[0], res[1]);
    for (int iteration = 0; iteration < FAST_ITERATIONS + 1; iteration++) {
        if (nrm <= tol) {
            span_t s = {H, V, span_length(l, arc, norm2(H, V), EA, &dummy),
                        iteration};
            return s;
        }
        if (iteration == FAST_ITERATIONS) {
            break;
        }
        /* Light cables in (H, V_C), heavy ones in (ln H, V_C). */
        const int linear = p->w * l < norm2(H, V);
        const double a = linear ? J[0] : J[0] * H, b = J[1];
        const double c = linear ? J[2] : J[2] * H, d = J[3];
        const double det = a * d - b * c;
        if (det <= 0.0 || !isfinite(det)) {
            break;
        }
        double d_H = -(d * res[0] - b * res[1]) / det;
        const double d_V = -(a * res[1] - c * res[0]) / det;
        if (!linear) {
            /* Python's max(-8.0, min(8.0, d_H)) */
            d_H = d_H < 8.0 ? d_H : 8.0;
            d_H = d_H > -8.0 ? d_H : -8.0;
        }
        double t = 1.0, H_new = H, V_new = V, r_new[2], J_new[4], n_new = nrm;
        int accepted = 0;
        for (int k = 0; k < FAST_HALVINGS; k++) {
            H_new = linear ? H + t * d_H : H * exp(t * d_H);
            V_new = V + t * d_V;
            if (!(H_new > 0.0)) {
                t *= 0.5;
                continue;
            }
            residual(H_new, V_new, p, r_new, J_new);
            n_new = norm2(r_new[0], r_new[1]);
            if (n_new < nrm || n_new <= tol) {
                accepted = 1;
                break;
            }
            t *= 0.5;
        }
        if (!accepted) {
            if (nrm <= STALL_FACTOR * tol) {
                span_t s = {H, V, span_length(l, arc, norm2(H, V), EA, &dummy),
                            iteration};
                return s;
            }
            break;
        }
        H = H_new, V = V_new, nrm = n_new;
        res[0] = r_new[0], res[1] = r_new[1];
        memcpy(J, J_new, sizeof J);
    }
    return nested_solve(H, V, p, tol, FAST_ITERATIONS);
}

/* The plant as built: plant.py's _dynamics_real (and _rigid_body). warm
 * holds each cable's last (H, V_C), read and written. */
static void
plant_real(const double *P, Py_ssize_t m, const double *x, const double *l,
           double *warm, double *xdot, double *tension, double *tension_winch)
{
    const double px = x[4], py = x[5], pz = x[6];
    const double wx = x[7], wy = x[8], wz = x[9];
    const double vx = x[10], vy = x[11], vz = x[12];
    const pose_t s = platform_pose(P, x);
    const double r00 = s.r[0], r01 = s.r[1], r02 = s.r[2];
    const double r10 = s.r[3], r11 = s.r[4], r12 = s.r[5];
    const double r20 = s.r[6], r21 = s.r[7], r22 = s.r[8];
    const double cx = s.c[0], cy = s.c[1], cz = s.c[2];

    double fx = 0.0, fy = 0.0, fz = 0.0;
    double tx = 0.0, ty = 0.0, tz = 0.0;
    for (Py_ssize_t i = 0; i < m; i++) {
        const double *k = P + HEADER + PER_CABLE_REAL * i;
        const double *F = k, *e = k + 9;
        const double bx = k[3], by = k[4], bz = k[5];
        const double EA = k[6], c = k[7], r = k[8], w = k[12];
        const double scale = k[13], offset = k[14];
        const double rx = r00 * bx + r01 * by + r02 * bz;
        const double ry = r10 * bx + r11 * by + r12 * bz;
        const double rz = r20 * bx + r21 * by + r22 * bz;
        const double Bx = px + rx, By = py + ry, Bz = pz + rz;
        const double lt = scale * l[i] + offset;
        double C[3];
        const double beta = pulley_exit(F, e, r, Bx, By, Bz, C);
        const double dx = Bx - C[0], dy = By - C[1], dz = Bz - C[2];
        const double d = sqrt(dx * dx + dy * dy + dz * dz);
        const double arc = r * beta;
        const double inv_d = d > 0.0 ? 1.0 / d : 0.0;
        const double ux = dx * inv_d, uy = dy * inv_d, uz = dz * inv_d;
        const double d_dot = ux * (vx + wy * rz - wz * ry) +
                             uy * (vy + wz * rx - wx * rz) +
                             uz * (vz + wx * ry - wy * rx);
        const int taut = !(arc + d <= lt);
        double tau, tau_w, gx, gy, gz;
        if (w == 0.0) {
            tau = taut ? EA / lt * (arc + d - lt) + c * d_dot : 0.0;
            if (!(tau > 0.0)) {
                tau = 0.0;
            }
            tau_w = tau;
            gx = -tau * ux, gy = -tau * uy, gz = -tau * uz;
        }
        else if (!(lt < INFINITY)) {
            tau = tau_w = gx = gy = gz = 0.0;
        }
        else {
            const double h = sqrt(dx * dx + dy * dy);
            const span_problem prob = {h, dz, lt, EA, w, arc};
            const span_t span = solve_span(&prob, warm[2 * i], warm[2 * i + 1]);
            warm[2 * i] = span.H;
            warm[2 * i + 1] = span.V;
            const double H = span.H, V_B = span.V + w * span.L;
            tau = sqrt(H * H + V_B * V_B);
            tau_w = sqrt(H * H + span.V * span.V);
            gx = 0.0, gy = 0.0;
            if (h > 0.0) {
                gx = -H * dx / h;
                gy = -H * dy / h;
            }
            gz = -V_B;
            /* Damping of the strain rate along the chord, c scaled by the
             * chord stiffness over EA/l_true, never making the cable push. */
            const double k = chord_stiffness(&prob, span.H, span.V);
            double damp = c * (k * lt / EA) * d_dot;
            if (tau + damp < 0.0) {
                damp = -tau;
            }
            gx = gx - damp * ux, gy = gy - damp * uy, gz = gz - damp * uz;
            const double tw = tau_w + damp;
            tau_w = 0.0 > tw ? 0.0 : tw; /* Python's max(tw, 0.0) */
            tau = tau + damp;
        }
        if (tension) {
            tension[i] = tau;
        }
        if (tension_winch) {
            tension_winch[i] = tau_w;
        }
        fx += gx;
        fy += gy;
        fz += gz;
        const double ex = rx - cx, ey = ry - cy, ez = rz - cz;
        tx += ey * gz - ez * gy;
        ty += ez * gx - ex * gz;
        tz += ex * gy - ey * gx;
    }
    if (!xdot) {
        return;
    }
    rigid_body(P, x, &s, fx, fy, fz, tx, ty, tz, xdot);
}

PyDoc_STRVAR(plant_real_doc,
             "plant_real(params, x, l, warm, xdot, tension, tension_winch) -> "
             "None\n\n"
             "CablePlant's derivative for a robot as built (pulleys, heavy\n"
             "cables, drum calibration): the 13 state derivatives into xdot,\n"
             "the tensions at B_i and at the winch into tension and\n"
             "tension_winch (each output may be None). warm (2m) holds each\n"
             "heavy cable's last (H, V_C), NaN for none, and is updated.\n"
             "params is plant.pack_real_robot(...). All arrays are float64\n"
             "and C-contiguous.");

static PyObject *
core_plant_real(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "plant_real(params, x, l, warm, xdot, tension, "
                        "tension_winch): 7 arguments");
        return NULL;
    }
    Py_buffer vp, vx, vl, vw, vd, vt, vtw;
    const int want_xdot = args[4] != Py_None, want_tension = args[5] != Py_None;
    const int want_winch = args[6] != Py_None;
    const Py_ssize_t m = get_params(args[0], &vp, PER_CABLE_REAL,
                                    "params: not a packed robot as built (see "
                                    "plant.pack_real_robot)");
    if (m < 0) {
        return NULL;
    }
    const double *Pp = (const double *)vp.buf;
    if (get_vector(args[1], &vx, NUM_STATES, 0, "x") != 0) {
        goto fail_p;
    }
    if (get_vector(args[2], &vl, m, 0, "l") != 0) {
        goto fail_x;
    }
    if (get_vector(args[3], &vw, 2 * m, 1, "warm") != 0) {
        goto fail_l;
    }
    if (want_xdot && get_vector(args[4], &vd, NUM_STATES, 1, "xdot") != 0) {
        goto fail_w;
    }
    if (want_tension && get_vector(args[5], &vt, m, 1, "tension") != 0) {
        goto fail_d;
    }
    if (want_winch && get_vector(args[6], &vtw, m, 1, "tension_winch") != 0) {
        goto fail_t;
    }
    plant_real(Pp, m, (const double *)vx.buf, (const double *)vl.buf,
               (double *)vw.buf, want_xdot ? (double *)vd.buf : NULL,
               want_tension ? (double *)vt.buf : NULL,
               want_winch ? (double *)vtw.buf : NULL);
    if (want_winch) {
        PyBuffer_Release(&vtw);
    }
    if (want_tension) {
        PyBuffer_Release(&vt);
    }
    if (want_xdot) {
        PyBuffer_Release(&vd);
    }
    PyBuffer_Release(&vw);
    PyBuffer_Release(&vl);
    PyBuffer_Release(&vx);
    PyBuffer_Release(&vp);
    Py_RETURN_NONE;

fail_t:
    if (want_tension) {
        PyBuffer_Release(&vt);
    }
fail_d:
    if (want_xdot) {
        PyBuffer_Release(&vd);
    }
fail_w:
    PyBuffer_Release(&vw);
fail_l:
    PyBuffer_Release(&vl);
fail_x:
    PyBuffer_Release(&vx);
fail_p:
    PyBuffer_Release(&vp);
    return NULL;
}

/* The room's clearances (systems/room.py, RoomMonitor): model/room.py's
 * formulas, pair by pair, for the check of every control period. */

static double
clamp01(double v)
{
    return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v);
}

/* The least distance between segments p0p1 and q0q1: model.room's
 * _segment_distance, its clamped closest points. */
static double
segment_distance(const double *p0, const double *p1, const double *q0,
                 const double *q1)
{
    double d1[3], d2[3], r[3];
    for (int k = 0; k < 3; k++) {
        d1[k] = p1[k] - p0[k];
        d2[k] = q1[k] - q0[k];
        r[k] = p0[k] - q0[k];
    }
    const double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    const double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    const double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    const double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
    const double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
    const double denom = a * e - b * b;
    double s = denom > 1e-18 * a * e ? clamp01((b * f - c * e) / denom) : 0.0;
    double t = (b * s + f) / e;
    if (t < 0.0) {
        t = 0.0;
        s = clamp01(-c / a);
    }
    else if (t > 1.0) {
        t = 1.0;
        s = clamp01((b - c) / a);
    }
    double sum = 0.0;
    for (int k = 0; k < 3; k++) {
        const double g = p0[k] + s * d1[k] - (q0[k] + t * d2[k]);
        sum += g * g;
    }
    return sqrt(sum);
}

PyDoc_STRVAR(room_doc,
             "room(p_WC, p_PB, X_WP, cables, platform, half, margin, samples,\n"
             "     out) -> None\n\n"
             "model.room.clearances in one call. p_WC, p_PB (m x 3): the\n"
             "exit points in W and the anchors in P; X_WP (12): R_WP\n"
             "row-major, then p_WP; cables (2 x k: i's, then j's) and platform\n"
             "(k'): cable numbers as floats; half (3): the platform box's half\n"
             "sizes; margin: the stretch next to the anchor left out; samples\n"
             "along each cable. out (k + k'): the cable pairs' clearances, then\n"
             "the cables' against the box.");

static PyObject *
core_room(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError,
                        "room(p_WC, p_PB, X_WP, cables, platform, half, margin, "
                        "samples, out): 9 arguments");
        return NULL;
    }
    const double margin = PyFloat_AsDouble(args[6]);
    const long samples = PyLong_AsLong(args[7]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    if (samples < 2) {
        PyErr_SetString(PyExc_ValueError, "samples: expected 2 at least");
        return NULL;
    }
    Py_buffer v[7];
    static const char *names[7] = {"p_WC", "p_PB", "X_WP", "cables",
                                   "platform", "half", "out"};
    const int argi[7] = {0, 1, 2, 3, 4, 5, 8};
    int got = 0;
    for (; got < 7; got++) {
        if (get_vector(args[argi[got]], &v[got], -1, got == 6, names[got]) != 0) {
            break;
        }
    }
    const Py_ssize_t m = v[0].len / 24, kc = got == 7 ? v[3].len / 16 : 0;
    const Py_ssize_t kp = got == 7 ? v[4].len / 8 : 0;
    if (got == 7 && (v[0].len != 24 * m || v[1].len != 24 * m || v[2].len != 96 ||
                     v[3].len != 16 * kc || v[5].len != 24 ||
                     v[6].len != 8 * (kc + kp))) {
        PyErr_SetString(PyExc_ValueError, "room: arrays of mismatched sizes");
        got = -got; /* release them all below */
    }
    if (got != 7) {
        for (int k = 0; k < (got < 0 ? -got : got); k++) {
            PyBuffer_Release(&v[k]);
        }
        return NULL;
    }
    const double *C = v[0].buf, *PB = v[1].buf, *X = v[2].buf;
    const double *cables = v[3].buf, *platform = v[4].buf, *half = v[5].buf;
    double *out = v[6].buf;
    const double *p = X + 9;
    int bad = 0;
    /* The anchors in W. */
    double *B = PyMem_Malloc(sizeof(double) * 3 * (size_t)(m > 0 ? m : 1));
    if (B == NULL) {
        PyErr_NoMemory();
        bad = 1;
    }
    for (Py_ssize_t i = 0; !bad && i < m; i++) {
        const double *b = PB + 3 * i;
        for (int k = 0; k < 3; k++) {
            B[3 * i + k] =
                p[k] + (X[3 * k] * b[0] + X[3 * k + 1] * b[1] + X[3 * k + 2] * b[2]);
        }
    }
    for (Py_ssize_t q = 0; !bad && q < kc + kp; q++) {
        const double fi = q < kc ? cables[q] : platform[q - kc];
        const double fj = q < kc ? cables[kc + q] : 0.0;
        if (!(fi >= 0.0 && fi < (double)m && fj >= 0.0 && fj < (double)m)) {
            PyErr_SetString(PyExc_ValueError, "room: a cable number out of range");
            bad = 1;
            break;
        }
        const Py_ssize_t i = (Py_ssize_t)fi, j = (Py_ssize_t)fj;
        if (q < kc) {
            out[q] = segment_distance(C + 3 * i, B + 3 * i, C + 3 * j, B + 3 * j);
            continue;
        }
        /* Cable i against the box, sampled from `margin` off its anchor. */
        double span[3], base[3], span_P[3];
        for (int k = 0; k < 3; k++) {
            span[k] = C[3 * i + k] - B[3 * i + k];
        }
        const double length =
            sqrt(span[0] * span[0] + span[1] * span[1] + span[2] * span[2]);
        double start = 1.0;
        if (length > 0.0) {
            start = margin / length < 1.0 ? margin / length : 1.0;
        }
        for (int k = 0; k < 3; k++) { /* R_WPᵀ (B_i − p), R_WPᵀ span */
            const double dx = B[3 * i] - p[0], dy = B[3 * i + 1] - p[1];
            const double dz = B[3 * i + 2] - p[2];
            base[k] = X[k] * dx + X[3 + k] * dy + X[6 + k] * dz;
            span_P[k] = X[k] * span[0] + X[3 + k] * span[1] + X[6 + k] * span[2];
        }
        const double step = (1.0 - start) / (double)(samples - 1);
        double best = INFINITY;
        for (long s = 0; s < samples; s++) {
            /* numpy.linspace(start, 1, samples): start + s step, the last 1. */
            const double u = s == samples - 1 ? 1.0 : (double)s * step + start;
            double sum = 0.0;
            for (int k = 0; k < 3; k++) {
                const double o = fabs(base[k] + u * span_P[k]) - half[k];
                if (o > 0.0) {
                    sum += o * o;
                }
            }
            if (sum < best) {
                best = sum;
            }
        }
        out[q] = sqrt(best);
    }
    PyMem_Free(B);
    for (int k = 0; k < 7; k++) {
        PyBuffer_Release(&v[k]);
    }
    if (bad) {
        return NULL;
    }
    Py_RETURN_NONE;
}


/* --- The controller's arithmetic (systems/control.py, systems/tca.py) -------
 *
 * One call per block and control period, in place of the numpy code of
 * model/features.py, model/control.py, model/kinematics.py and model/tca.py
 * that stays the reference. Once per period a block's numpy calls cost
 * several times what they cost in a loop of their own (the interpreter and
 * numpy are cold between two periods), so the speed is in making one call.
 * The formulas are those of the reference, written out in scalars: they
 * agree with it to rounding, not bit for bit (numpy's 3x3 products round
 * their own way). Where the reference raises or warns (a singular L_s, a
 * zero depth), these return NaN and the caller runs the reference. */

/* A buffer argument of the functions below: its number of items (-1: any),
 * whether it is written, its name for the error message. */
typedef struct {
    Py_ssize_t n;
    int writable;
    const char *name;
} vector_spec;

static void
release_vectors(Py_buffer *views, int count)
{
    while (count-- > 0) {
        PyBuffer_Release(&views[count]);
    }
}

/* views[k] from objs[k] by get_vector with spec[k], for k < count; on a
 * failure the ones already got are released and -1 returned. */
static int
get_vectors(PyObject *const *objs, const vector_spec *spec, int count,
            Py_buffer *views)
{
    for (int k = 0; k < count; k++) {
        if (get_vector(objs[k], &views[k], spec[k].n, spec[k].writable,
                       spec[k].name) != 0) {
            release_vectors(views, k);
            return -1;
        }
    }
    return 0;
}

/* features.theta_u_from_rows on a row-major 3x3; 0 when it needs the
 * reference's handling of a non-rotation (a zero divisor). */
static int
theta_u_rows(const double *m, double *tu)
{
    const double tr = m[0] + m[4] + m[8];
    int k = 0;
    double top = tr;
    if (m[0] > top) {
        k = 1;
        top = m[0];
    }
    if (m[4] > top) {
        k = 2;
        top = m[4];
    }
    if (m[8] > top) {
        k = 3;
    }
    double w, v[3];
    if (k == 0) {
        w = 0.5 * sqrt(fmax(1.0 + tr, 0.0));
        const double f = 4.0 * w;
        if (f == 0.0) {
            return 0;
        }
        v[0] = (m[7] - m[5]) / f;
        v[1] = (m[2] - m[6]) / f;
        v[2] = (m[3] - m[1]) / f;
    }
    else {
        const int i = k - 1, j = (i + 1) % 3, l = (i + 2) % 3;
        v[i] = 0.5 * sqrt(fmax(1.0 + m[4 * i] - m[4 * j] - m[4 * l], 0.0));
        const double f = 4.0 * v[i];
        if (f == 0.0) {
            return 0;
        }
        w = (m[3 * l + j] - m[3 * j + l]) / f;
        v[j] = (m[3 * j + i] + m[3 * i + j]) / f;
        v[l] = (m[3 * l + i] + m[3 * i + l]) / f;
    }
    if (w < 0.0) {
        w = -w;
        v[0] = -v[0];
        v[1] = -v[1];
        v[2] = -v[2];
    }
    const double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (n < 1e-12) { /* θ ≈ 2 n / w, small θ */
        const double g = fmax(w, 1e-300);
        for (int a = 0; a < 3; a++) {
            tu[a] = 2.0 * v[a] / g;
        }
    }
    else {
        const double g = 2.0 * atan2(n, w);
        for (int a = 0; a < 3; a++) {
            tu[a] = g * v[a] / n;
        }
    }
    return 1;
}

PyDoc_STRVAR(servo_doc,
             "servo_2half(s, s_star, Z, tu, out) -> float\n\n"
             "The 2½D law's L_s^-1 e (eq. 2 without -λ), e = s - s_star, into\n"
             "out (6) in Drake's order [ω; v]; returns |e|. L_s is built as\n"
             "model.features.interaction_matrix at R_CdC = exp([tu]x) (Z the\n"
             "depth, x, y = s[3], s[4]). NaN in out where the reference raises\n"
             "(singular L_s, zero depth).");

static PyObject *
core_servo_2half(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError,
                        "servo_2half(s, s_star, Z, tu, out): 5 arguments");
        return NULL;
    }
    const double Z = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    PyObject *const objs[4] = {args[0], args[1], args[3], args[4]};
    static const vector_spec spec[4] = {
        {6, 0, "s"}, {6, 0, "s_star"}, {3, 0, "tu"}, {6, 1, "out"}};
    Py_buffer v[4];
    if (get_vectors(objs, spec, 4, v) != 0) {
        return NULL;
    }
    const double *s = v[0].buf, *s_star = v[1].buf, *t = v[2].buf;
    double *out = v[3].buf;
    double e[6], e2 = 0.0;
    for (int i = 0; i < 6; i++) {
        e[i] = s[i] - s_star[i];
        e2 += e[i] * e[i];
    }
    /* R = I + a [θu]x + b [θu]x², control.rotation_from_theta_u, with
     * [θu]x² = θu θuᵀ − θ² I. */
    const double th2 = t[0] * t[0] + t[1] * t[1] + t[2] * t[2];
    const double th = sqrt(th2);
    double a, b;
    if (th < 1e-6) {
        a = 1.0 - th * th / 6.0;
        b = 0.5 - th * th / 24.0;
    }
    else {
        a = sin(th) / th;
        b = (1.0 - cos(th)) / (th * th);
    }
    const double S[9] = {0.0, -t[2], t[1], t[2], 0.0, -t[0], -t[1], t[0], 0.0};
    double R[9];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            const double S2 = t[i] * t[j] - (i == j ? th2 : 0.0);
            R[3 * i + j] = (i == j ? 1.0 : 0.0) + a * S[3 * i + j] + b * S2;
        }
    }
    double tr[3];
    const double x = s[3], y = s[4];
    int ok = theta_u_rows(R, tr) && Z != 0.0;
    if (ok) {
        /* L_ω's third row, features._L_omega_row3_scalar. */
        const double n = sqrt(tr[0] * tr[0] + tr[1] * tr[1] + tr[2] * tr[2]);
        const double c = n < 1e-4 ? 1.0 / 12.0 + n * n / 720.0
                                  : (1.0 - 0.5 * n / tan(0.5 * n)) / (n * n);
        const double C[9] = {
            x * y,
            -(1.0 + x * x),
            y,
            1.0 + y * y,
            -x * y,
            -x,
            -0.5 * tr[1] + c * (tr[0] * tr[2]),
            0.5 * tr[0] + c * (tr[1] * tr[2]),
            1.0 + c * (-tr[1] * tr[1] - tr[0] * tr[0]),
        };
        /* v = Rᵀ e₁₋₃, then ω = C⁻¹ (e₄₋₆ − B v): L_s⁻¹ e with
         * L_s = [[R, 0], [B, C]] (features.interaction_matrix_inverse). */
        double v[3];
        for (int j = 0; j < 3; j++) {
            v[j] = R[j] * e[0] + R[3 + j] * e[1] + R[6 + j] * e[2];
        }
        const double r[3] = {
            e[3] - (-v[0] / Z + x * v[2] / Z),
            e[4] - (-v[1] / Z + y * v[2] / Z),
            e[5],
        };
        const double a00 = C[4] * C[8] - C[5] * C[7];
        const double a10 = C[5] * C[6] - C[3] * C[8];
        const double a20 = C[3] * C[7] - C[4] * C[6];
        const double det = C[0] * a00 + C[1] * a10 + C[2] * a20;
        ok = det != 0.0 && isfinite(det);
        if (ok) {
            const double K[9] = {
                a00,
                C[2] * C[7] - C[1] * C[8],
                C[1] * C[5] - C[2] * C[4],
                a10,
                C[0] * C[8] - C[2] * C[6],
                C[2] * C[3] - C[0] * C[5],
                a20,
                C[1] * C[6] - C[0] * C[7],
                C[0] * C[4] - C[1] * C[3],
            };
            for (int i = 0; i < 3; i++) {
                out[i] = (K[3 * i] * r[0] + K[3 * i + 1] * r[1] +
                          K[3 * i + 2] * r[2]) /
                         det;
                out[3 + i] = v[i];
            }
        }
    }
    if (!ok) {
        for (int i = 0; i < 6; i++) {
            out[i] = NAN;
        }
    }
    release_vectors(v, 4);
    return PyFloat_FromDouble(sqrt(e2));
}

PyDoc_STRVAR(cable_velocity_doc,
             "cable_velocity(p_WA, p_PB, M, V, out) -> None\n\n"
             "l_dot = A V (eq. 5-6) into out (m): A the Jacobian of\n"
             "model.kinematics.jacobian at the pose whose 3x4 [R | p] is M,\n"
             "given column by column (GetAsMatrix34().T: Rᵀ row-major, then\n"
             "p), for p_WA, p_PB (m x 3) and V = [ω; v] in P.");

static PyObject *
core_cable_velocity(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError,
                        "cable_velocity(p_WA, p_PB, M, V, out): 5 arguments");
        return NULL;
    }
    Py_buffer v[5];
    static const vector_spec first = {-1, 0, "p_WA"};
    if (get_vectors(args, &first, 1, v) != 0) {
        return NULL;
    }
    const Py_ssize_t m = v[0].len / 24;
    if (v[0].len != 24 * m) {
        PyErr_SetString(PyExc_ValueError, "p_WA: expected m x 3 numbers");
        release_vectors(v, 1);
        return NULL;
    }
    const vector_spec rest[4] = {
        {3 * m, 0, "p_PB"}, {12, 0, "M"}, {6, 0, "V"}, {m, 1, "out"}};
    if (get_vectors(args + 1, rest, 4, v + 1) != 0) {
        release_vectors(v, 1);
        return NULL;
    }
    const double *A = v[0].buf, *B = v[1].buf, *M = v[2].buf, *V = v[3].buf;
    double *out = v[4].buf;
    for (Py_ssize_t i = 0; i < m; i++) {
        const double *Ai = A + 3 * i, *Bi = B + 3 * i;
        double q[3];
        for (int r = 0; r < 3; r++) { /* p_AB_W = p + R p_PB − p_WA */
            q[r] = M[9 + r] + (M[r] * Bi[0] + M[3 + r] * Bi[1] + M[6 + r] * Bi[2]) -
                   Ai[r];
        }
        const double d = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        double u[3];
        for (int c = 0; c < 3; c++) { /* u_P = Rᵀ u_W */
            u[c] = (M[3 * c] * q[0] + M[3 * c + 1] * q[1] + M[3 * c + 2] * q[2]) / d;
        }
        out[i] = (Bi[1] * u[2] - Bi[2] * u[1]) * V[0] +
                 (Bi[2] * u[0] - Bi[0] * u[2]) * V[1] +
                 (Bi[0] * u[1] - Bi[1] * u[0]) * V[2] + u[0] * V[3] + u[1] * V[4] +
                 u[2] * V[5];
    }
    release_vectors(v, 5);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(pose_step_doc,
             "pose_step(q, p, V, T, out) -> None\n\n"
             "The pose estimator's integration step X · exp(V T) (SE(3),\n"
             "model.control.se3_exp_scalar) of the pose with unit quaternion\n"
             "q (w, x, y, z) and translation p, V = [ω; v] in P: out (7) =\n"
             "the renormalised quaternion, then the translation.");

static PyObject *
core_pose_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "pose_step(q, p, V, T, out): 5 arguments");
        return NULL;
    }
    const double T = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    PyObject *const objs[4] = {args[0], args[1], args[2], args[4]};
    static const vector_spec spec[4] = {
        {4, 0, "q"}, {3, 0, "p"}, {6, 0, "V"}, {7, 1, "out"}};
    Py_buffer v[4];
    if (get_vectors(objs, spec, 4, v) != 0) {
        return NULL;
    }
    const double *q = v[0].buf, *p = v[1].buf, *V = v[2].buf;
    double *out = v[3].buf;
    const double wx = V[0] * T, wy = V[1] * T, wz = V[2] * T;
    const double rx = V[3] * T, ry = V[4] * T, rz = V[5] * T;
    const double th2 = wx * wx + wy * wy + wz * wz;
    const double th = sqrt(th2);
    double b, c, s_half;
    if (th < 1e-6) {
        b = 0.5 - th2 / 24.0;
        c = 1.0 / 6.0 - th2 / 120.0;
        s_half = 0.5 - th2 / 48.0;
    }
    else {
        b = (1.0 - cos(th)) / th2;
        c = (th - sin(th)) / (th2 * th);
        s_half = sin(0.5 * th) / th;
    }
    const double dw = cos(0.5 * th), dx = s_half * wx, dy = s_half * wy,
                 dz = s_half * wz;
    const double ax = wy * rz - wz * ry, ay = wz * rx - wx * rz, az = wx * ry - wy * rx;
    const double cx = wy * az - wz * ay, cy = wz * ax - wx * az, cz = wx * ay - wy * ax;
    const double dp[3] = {rx + b * ax + c * cx, ry + b * ay + c * cy,
                          rz + b * az + c * cz};
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    double n[4] = {
        w * dw - x * dx - y * dy - z * dz,
        w * dx + x * dw + y * dz - z * dy,
        w * dy - x * dz + y * dw + z * dx,
        w * dz + x * dy - y * dx + z * dw,
    };
    const double norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3]);
    const double R[9] = {
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
        2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y),
    };
    for (int i = 0; i < 4; i++) {
        out[i] = n[i] / norm;
    }
    for (int i = 0; i < 3; i++) {
        out[4 + i] = p[i] + (R[3 * i] * dp[0] + R[3 * i + 1] * dp[1] +
                             R[3 * i + 2] * dp[2]);
    }
    release_vectors(v, 4);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(matvec_doc,
             "matvec(A, x, out) -> None\n\n"
             "out (n) = A x for A (n x k, row-major) and x (k): the adjoint's\n"
             "6 x 6 product.");

static PyObject *
core_matvec(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "matvec(A, x, out): 3 arguments");
        return NULL;
    }
    /* x and out first: their sizes give A's. */
    static const vector_spec spec[2] = {{-1, 0, "x"}, {-1, 1, "out"}};
    Py_buffer v[3];
    if (get_vectors(args + 1, spec, 2, v) != 0) {
        return NULL;
    }
    const Py_ssize_t k = v[0].len / 8, n = v[1].len / 8;
    const vector_spec spec_A = {n * k, 0, "A"};
    if (get_vectors(args, &spec_A, 1, v + 2) != 0) {
        release_vectors(v, 2);
        return NULL;
    }
    const double *A = v[2].buf, *x = v[0].buf;
    double *out = v[1].buf;
    for (Py_ssize_t i = 0; i < n; i++) {
        double sum = 0.0;
        for (Py_ssize_t j = 0; j < k; j++) {
            sum += A[i * k + j] * x[j];
        }
        out[i] = sum;
    }
    release_vectors(v, 3);
    Py_RETURN_NONE;
}


PyDoc_STRVAR(tca_doc,
             "tca(tension, tau_t, k_c, out) -> None\n\n"
             "Eq. 11 into out (m), model.tca.tension_correction's formula:\n"
             "out_i = -k_c (tau_t - tension_i) where that deficit is positive\n"
             "and the reading finite, else 0 (the same bits).");

static PyObject *
core_tca(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "tca(tension, tau_t, k_c, out): 4 arguments");
        return NULL;
    }
    const double tau_t = PyFloat_AsDouble(args[1]);
    const double k_c = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Py_buffer v[2];
    static const vector_spec spec_tau = {-1, 0, "tension"};
    if (get_vectors(args, &spec_tau, 1, v) != 0) {
        return NULL;
    }
    const Py_ssize_t m = v[0].len / 8;
    const vector_spec spec_out = {m, 1, "out"};
    if (get_vectors(args + 3, &spec_out, 1, v + 1) != 0) {
        release_vectors(v, 1);
        return NULL;
    }
    const double *tau = v[0].buf;
    double *out = v[1].buf;
    for (Py_ssize_t i = 0; i < m; i++) {
        const double deficit = tau_t - tau[i];
        out[i] = (isfinite(tau[i]) && deficit > 0.0) ? -k_c * deficit : 0.0;
    }
    release_vectors(v, 2);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(box_outside_doc,
             "box_outside(M, corners_P, floor_z, frame_min, frame_max) -> bool\n\n"
             "Whether a corner of the platform's box (corners_P, 8 x 3 about P)\n"
             "at the pose whose 3x4 [R | p] is M (GetAsMatrix34().T) is below\n"
             "floor_z or outside the frame (frame_min: x, y; frame_max: x, y,\n"
             "z): systems.room.RoomMonitor's test.");

static PyObject *
core_box_outside(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError,
                        "box_outside(M, corners_P, floor_z, frame_min, frame_max): "
                        "5 arguments");
        return NULL;
    }
    const double floor_z = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    PyObject *const objs[4] = {args[0], args[1], args[3], args[4]};
    static const vector_spec spec[4] = {
        {12, 0, "M"}, {-1, 0, "corners_P"}, {2, 0, "frame_min"}, {3, 0, "frame_max"}};
    Py_buffer v[4];
    if (get_vectors(objs, spec, 4, v) != 0) {
        return NULL;
    }
    const double *M = v[0].buf, *C = v[1].buf, *lo = v[2].buf, *hi = v[3].buf;
    const Py_ssize_t n = v[1].len / 24;
    int out = 0;
    for (Py_ssize_t k = 0; k < n && !out; k++) {
        double w[3];
        for (int r = 0; r < 3; r++) {
            w[r] = M[9 + r] + (M[r] * C[3 * k] + M[3 + r] * C[3 * k + 1] +
                               M[6 + r] * C[3 * k + 2]);
        }
        out = w[2] < floor_z || w[0] < lo[0] || w[1] < lo[1] || w[0] > hi[0] ||
              w[1] > hi[1] || w[2] > hi[2];
    }
    release_vectors(v, 4);
    return PyBool_FromLong(out);
}


PyDoc_STRVAR(sensor_sample_doc,
             "sensor_sample(tension, bias, noise, min_N, max_N, out) -> None\n\n"
             "The tension sensors' sample into out (m): (tension + bias) +\n"
             "noise (noise None: none), then clipped to [min_N, max_N] with\n"
             "NaN kept, as systems.sensors.TensionSensors (the same bits).");

static PyObject *
core_sensor_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "sensor_sample(tension, bias, noise, "
                                         "min_N, max_N, out): 6 arguments");
        return NULL;
    }
    const double lo = PyFloat_AsDouble(args[3]);
    const double hi = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    /* tension first (its size is m), then out, bias and the noise if any */
    Py_buffer v[4];
    static const vector_spec spec_tau = {-1, 0, "tension"};
    if (get_vectors(args, &spec_tau, 1, v) != 0) {
        return NULL;
    }
    const Py_ssize_t m = v[0].len / 8;
    const int count = args[2] != Py_None ? 4 : 3;
    PyObject *const objs[3] = {args[5], args[1], args[2]};
    const vector_spec spec[3] = {{m, 1, "out"}, {m, 0, "bias"}, {m, 0, "noise"}};
    if (get_vectors(objs, spec, count - 1, v + 1) != 0) {
        release_vectors(v, 1);
        return NULL;
    }
    const double *t = v[0].buf, *b = v[2].buf;
    const double *n = count == 4 ? v[3].buf : NULL;
    double *out = v[1].buf;
    for (Py_ssize_t i = 0; i < m; i++) {
        double x = t[i] + b[i];
        if (n != NULL) {
            x += n[i];
        }
        x = x < lo ? lo : x; /* NaN compares false: kept */
        out[i] = x > hi ? hi : x;
    }
    release_vectors(v, count);
    Py_RETURN_NONE;
}


/* x = R v + p for a pose given as (r, p) with r row-major. */
static inline void
transform_point(const double *r, const double *p, const double *v, double *x)
{
    for (int i = 0; i < 3; i++) {
        x[i] = p[i] + (r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2]);
    }
}

PyDoc_STRVAR(features_doc,
             "features_2half(R_CT, p_CT, X_CdT, out) -> bool\n\n"
             "The 2½D features of the tag's pose (R_CT row-major, p_CT with\n"
             "p_CT.z > 0) against X_CdT (12: R_CdT row-major, then p_CdT),\n"
             "model.features.features_with_rotation's formulas: out (25) =\n"
             "[s (6), Z, θu (3), x_o, y_o, 1, X_CT as 3x4 row-major], the\n"
             "FeatureExtraction's state. False where θu needs the reference\n"
             "(not a rotation).");

static PyObject *
core_features_2half(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError,
                        "features_2half(R_CT, p_CT, X_CdT, out): 4 arguments");
        return NULL;
    }
    static const vector_spec spec[4] = {
        {9, 0, "R_CT"}, {3, 0, "p_CT"}, {12, 0, "X_CdT"}, {25, 1, "out"}};
    Py_buffer v[4];
    if (get_vectors(args, spec, 4, v) != 0) {
        return NULL;
    }
    const double *R = v[0].buf, *p = v[1].buf, *D = v[2].buf;
    double *out = v[3].buf;
    /* X_CdC = X_CdT · X_CT⁻¹: R_CdC = R_CdT R_CTᵀ, p_CdC = p_CdT − R_CdC p_CT */
    double Rc[9];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            Rc[3 * i + j] = D[3 * i] * R[3 * j] + D[3 * i + 1] * R[3 * j + 1] +
                            D[3 * i + 2] * R[3 * j + 2];
        }
    }
    double tu[3];
    const int ok = theta_u_rows(Rc, tu);
    if (ok) {
        const double Z = p[2];
        const double x = p[0] / Z, y = p[1] / Z;
        for (int i = 0; i < 3; i++) {
            out[i] = D[9 + i] - (Rc[3 * i] * p[0] + Rc[3 * i + 1] * p[1] +
                                 Rc[3 * i + 2] * p[2]);
        }
        out[3] = x;
        out[4] = y;
        out[5] = tu[2];
        out[6] = Z;
        out[7] = tu[0];
        out[8] = tu[1];
        out[9] = tu[2];
        out[10] = x;
        out[11] = y;
        out[12] = 1.0;
        for (int i = 0; i < 3; i++) {
            out[13 + 4 * i] = R[3 * i];
            out[14 + 4 * i] = R[3 * i + 1];
            out[15 + 4 * i] = R[3 * i + 2];
            out[16 + 4 * i] = p[i];
        }
    }
    release_vectors(v, 4);
    return PyBool_FromLong(ok);
}

PyDoc_STRVAR(project_tag_doc,
             "project_tag(M_WP, X_CP, X_WT, p_TQ, camera, out) -> bool\n\n"
             "The ideal pinhole's view of the tag (systems.camera.\n"
             "GeometricCamera without lens): X_CT = X_CP · X_WP⁻¹ · X_WT with\n"
             "M_WP the platform's pose as GetAsMatrix34().T (Rᵀ row-major,\n"
             "then p), X_CP and X_WT (12: R row-major, then p), the corners\n"
             "p_TQ (4 x 3) and camera = (fx, fy, cx, cy, width, height,\n"
             "margin): a corner counts as in the image at least margin px\n"
             "inside its border (0: GeometricCamera's test). The\n"
             "corners' pixels go into out (9: u0, v0, ..., u3, v3, 1, the\n"
             "camera's state); returns whether the tag faces the camera with\n"
             "every corner in front of it and in the image.");

static PyObject *
core_project_tag(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "project_tag(M_WP, X_CP, X_WT, p_TQ, camera, out): "
                        "6 arguments");
        return NULL;
    }
    static const vector_spec spec[6] = {{12, 0, "M_WP"}, {12, 0, "X_CP"},
                                        {12, 0, "X_WT"}, {12, 0, "p_TQ"},
                                        {7, 0, "camera"}, {9, 1, "out"}};
    Py_buffer v[6];
    if (get_vectors(args, spec, 6, v) != 0) {
        return NULL;
    }
    const double *M = v[0].buf, *A = v[1].buf, *B = v[2].buf, *Q = v[3].buf,
                 *cam = v[4].buf;
    double *out = v[5].buf;
    /* X_PW = X_WP⁻¹: R_PW = R_WPᵀ (M's first nine, row-major), p_PW = −R_PW p_WP */
    double Rpw[9], ppw[3], Rcw[9], pcw[3], Rct[9], pct[3];
    for (int i = 0; i < 9; i++) {
        Rpw[i] = M[i];
    }
    for (int i = 0; i < 3; i++) {
        ppw[i] = -(Rpw[3 * i] * M[9] + Rpw[3 * i + 1] * M[10] + Rpw[3 * i + 2] * M[11]);
    }
    /* X_CW = X_CP · X_PW, then X_CT = X_CW · X_WT */
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            Rcw[3 * i + j] = A[3 * i] * Rpw[j] + A[3 * i + 1] * Rpw[3 + j] +
                             A[3 * i + 2] * Rpw[6 + j];
        }
    }
    transform_point(A, A + 9, ppw, pcw);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            Rct[3 * i + j] = Rcw[3 * i] * B[j] + Rcw[3 * i + 1] * B[3 + j] +
                             Rcw[3 * i + 2] * B[6 + j];
        }
    }
    transform_point(Rcw, pcw, B + 9, pct);
    /* The printed face towards the camera: p_CT · z_T < 0. */
    int visible = pct[0] * Rct[2] + pct[1] * Rct[5] + pct[2] * Rct[8] < 0.0;
    const double lo = -0.5 + cam[6];
    const double u_max = cam[4] - 0.5 - cam[6], v_max = cam[5] - 0.5 - cam[6];
    for (int k = 0; k < 4 && visible; k++) {
        double c[3];
        transform_point(Rct, pct, Q + 3 * k, c);
        if (!(c[2] > 0.0)) {
            visible = 0;
            break;
        }
        const double u = c[0] / c[2] * cam[0] + cam[2];
        const double w = c[1] / c[2] * cam[1] + cam[3];
        if (!(lo <= u && u <= u_max && lo <= w && w <= v_max)) {
            visible = 0;
            break;
        }
        out[2 * k] = u;
        out[2 * k + 1] = w;
    }
    out[8] = 1.0;
    release_vectors(v, 6);
    return PyBool_FromLong(visible);
}

static PyMethodDef methods[] = {
    {"plant", (PyCFunction)(void (*)(void))core_plant, METH_FASTCALL, plant_doc},
    {"winches", (PyCFunction)(void (*)(void))core_winches, METH_FASTCALL,
     winches_doc},
    {"plant_real", (PyCFunction)(void (*)(void))core_plant_real, METH_FASTCALL,
     plant_real_doc},
    {"room", (PyCFunction)(void (*)(void))core_room, METH_FASTCALL, room_doc},
    {"servo_2half", (PyCFunction)(void (*)(void))core_servo_2half, METH_FASTCALL,
     servo_doc},
    {"cable_velocity", (PyCFunction)(void (*)(void))core_cable_velocity,
     METH_FASTCALL, cable_velocity_doc},
    {"pose_step", (PyCFunction)(void (*)(void))core_pose_step, METH_FASTCALL,
     pose_step_doc},
    {"matvec", (PyCFunction)(void (*)(void))core_matvec, METH_FASTCALL, matvec_doc},
    {"tca", (PyCFunction)(void (*)(void))core_tca, METH_FASTCALL, tca_doc},
    {"features_2half", (PyCFunction)(void (*)(void))core_features_2half,
     METH_FASTCALL, features_doc},
    {"project_tag", (PyCFunction)(void (*)(void))core_project_tag, METH_FASTCALL,
     project_tag_doc},
    {"sensor_sample", (PyCFunction)(void (*)(void))core_sensor_sample, METH_FASTCALL,
     sensor_sample_doc},
    {"box_outside", (PyCFunction)(void (*)(void))core_box_outside, METH_FASTCALL,
     box_outside_doc},
    {NULL, NULL, 0, NULL},
};

/* Bumped whenever a signature or the params layout changes: plant.py uses
 * the module only if its VERSION is the one it was written for, so a stale
 * build left in the tree falls back to Python instead of misreading. */
#define CORE_VERSION 1

/* plant_real's own version (plant.REAL_VERSION), so that the robot-as-built
 * law can change without touching CORE_VERSION's functions. */
#define REAL_VERSION 1

static int
exec_module(PyObject *mod)
{
    if (PyModule_AddIntConstant(mod, "REAL_VERSION", REAL_VERSION) != 0) {
        return -1;
    }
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
    .m_doc = "The compiled derivatives of CablePlant and Winches, and the "
             "controller's arithmetic; plant.py, winches.py and cdpr_drake.model "
             "hold the Python reference.",
    .m_size = 0,
    .m_methods = methods,
    .m_slots = slots,
};

PyMODINIT_FUNC
PyInit_cable_core(void)
{
    return PyModuleDef_Init(&module);
}

/*
 * kejia_arm.planning.world._depth - the edge-keeping 3 x 3 smoothing of a depth image, at given pixels.
 *
 * smooth_at(z, valid, h, w, rows, cols, gate, out) writes, for each pixel (rows[k], cols[k]) of the
 * h x w image z (float64, C order) whose reading is valid (valid: one byte a pixel, nonzero = a
 * reading), the mean of the valid readings of its 3 x 3 neighbourhood (inside the image) that lie
 * within `gate` of its own; a pixel without a reading gets z as it is. The arithmetic is that of
 * planning/world/depth_readings.py's numpy sums, in their order: the nine offsets row by row
 * (dr = -1, 0, 1; dc = -1, 0, 1 within each), each neighbour used where |n - own| <= gate, the
 * total and the count (as doubles) summed in that order from 0, then total / max(count, 1).
 * Adding 0.0 for an unused neighbour (what the numpy sums do) leaves a total of readings (> 0)
 * as it was, so skipping it here gives the same bits. Built with -ffp-contract=off: no fused
 * multiply-add, the same roundings as numpy's separate operations.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

static int get(PyObject *o, Py_buffer *b, int writable)
{
    return PyObject_GetBuffer(o, b, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0));
}

static PyObject *py_smooth_at(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "_depth.smooth_at: expected 8 arguments, got %zd", nargs);
        return NULL;
    }
    const Py_ssize_t h = PyLong_AsSsize_t(args[2]), w = PyLong_AsSsize_t(args[3]);
    const double gate = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer bz, bv, br, bc, bo;
    Py_buffer *held[5] = {&bz, &bv, &br, &bc, &bo};
    PyObject *src[5] = {args[0], args[1], args[4], args[5], args[7]};
    int n_held = 0;
    PyObject *res = NULL;
    for (; n_held < 5; n_held++)
        if (get(src[n_held], held[n_held], n_held == 4) < 0)
            goto done;
    const Py_ssize_t n = br.len / (Py_ssize_t)sizeof(int64_t);
    if (bz.itemsize != 8 || bv.itemsize != 1 || br.itemsize != 8 || bc.itemsize != 8 || bo.itemsize != 8 ||
        h < 1 || w < 1 || bz.len != h * w * (Py_ssize_t)sizeof(double) || bv.len != h * w ||
        br.len != n * (Py_ssize_t)sizeof(int64_t) || bc.len != br.len || bo.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "_depth.smooth_at: z must be (h, w) float64, valid (h, w) bytes, rows and "
                                          "cols (n,) int64, out (n,) float64");
        goto done;
    }
    const double *z = (const double *)bz.buf;
    const uint8_t *ok = (const uint8_t *)bv.buf;
    const int64_t *rows = (const int64_t *)br.buf, *cols = (const int64_t *)bc.buf;
    double *out = (double *)bo.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        if (rows[k] < 0 || rows[k] >= h || cols[k] < 0 || cols[k] >= w) {
            PyErr_SetString(PyExc_IndexError, "_depth.smooth_at: a pixel lies outside the image");
            goto done;
        }
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        const Py_ssize_t r = (Py_ssize_t)rows[k], c = (Py_ssize_t)cols[k], at = r * w + c;
        if (!ok[at]) {
            out[k] = z[at];
            continue;
        }
        const double own = z[at];
        double total = 0.0, count = 0.0;
        /* the neighbours inside the image, row by row; each used or not without a branch (a neighbour left out adds
           0.0 to the total and to the count, which leaves them as they were) */
        const int r0 = r > 0 ? -1 : 0, r1 = r < h - 1 ? 1 : 0, c0 = c > 0 ? -1 : 0, c1 = c < w - 1 ? 1 : 0;
        for (int dr = r0; dr <= r1; dr++) {
            const double *zr = z + (r + dr) * w + c;
            const uint8_t *okr = ok + (r + dr) * w + c;
            for (int dc = c0; dc <= c1; dc++) {
                const double v = zr[dc];
                const int use = (okr[dc] != 0) & (fabs(v - own) <= gate);
                total += use ? v : 0.0;
                count += (double)use;
            }
        }
        out[k] = total / (count > 1.0 ? count : 1.0);
    }
    Py_INCREF(Py_None);
    res = Py_None;
done:
    for (int i = 0; i < n_held; i++)
        PyBuffer_Release(held[i]);
    return res;
}

static PyMethodDef methods[] = {
    {"smooth_at", (PyCFunction)(void (*)(void))py_smooth_at, METH_FASTCALL,
     "smooth_at(z, valid, h, w, rows, cols, gate, out) -> None. The gated 3 x 3 mean of a depth image at pixels."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_depth", "The edge-keeping 3 x 3 smoothing of a depth image, at given pixels.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__depth(void) { return PyModule_Create(&module); }

/*
 * kejia_arm.planning.world._perceived - the compiled loops of the perceived world's build
 * (planning/world/perceived.py, depth_readings.py): the edge-keeping 3 x 3 smoothing of a depth image at
 * given pixels, and which points lie within a margin of any of a few shapes.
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
#include <string.h>

/* The n arrays' buffers, C-contiguous, the last (the output) writable: how many are held (n, or fewer after an error,
 * which is then set); release_all gives back that many. */
static int get_all(PyObject *const *src, Py_buffer *const *held, int n)
{
    int k = 0;
    for (; k < n; k++)
        if (PyObject_GetBuffer(src[k], held[k], PyBUF_C_CONTIGUOUS | (k == n - 1 ? PyBUF_WRITABLE : 0)) < 0)
            break;
    return k;
}

static void release_all(Py_buffer *const *held, int n)
{
    for (int k = 0; k < n; k++)
        PyBuffer_Release(held[k]);
}

/* v where use is 1, +0.0 where it is 0: by masking v's bits, without a branch (a reading is used or not as the scene
 * has it, which no branch predictor foresees; a branch there took three times as long). */
static inline double kept_if(double v, int use)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    bits &= (uint64_t)0 - (uint64_t)use;
    memcpy(&v, &bits, sizeof v);
    return v;
}

/* smooth_at's value at one pixel (r, c) inside the image. A neighbour is used where it holds a reading within the
 * gate of the pixel's own (one left out adds +0.0 to the total, which leaves a total of readings as it was). The
 * count is an integer (at most 9, so its double is exact: the same quotient). A pixel not on the image's border has
 * all nine neighbours: those are summed unrolled, in the same order. */
static inline double smooth_pixel(const double *z, const uint8_t *ok, Py_ssize_t h, Py_ssize_t w, Py_ssize_t r,
                                  Py_ssize_t c, double gate)
{
    const Py_ssize_t at = r * w + c;
    if (!ok[at])
        return z[at];
    const double own = z[at];
    double total = 0.0;
    int count = 0;
#define SMOOTH_ADD(zp, okp, o)                                                                                        \
    do {                                                                                                               \
        const double v_ = (zp)[o];                                                                                     \
        const int use_ = ((okp)[o] != 0) & (fabs(v_ - own) <= gate);                                                   \
        total += kept_if(v_, use_);                                                                                    \
        count += use_;                                                                                                 \
    } while (0)
    if (r > 0 && r < h - 1 && c > 0 && c < w - 1) {
        const double *zp = z + at - w - 1;
        const uint8_t *okp = ok + at - w - 1;
        SMOOTH_ADD(zp, okp, 0);
        SMOOTH_ADD(zp, okp, 1);
        SMOOTH_ADD(zp, okp, 2);
        SMOOTH_ADD(zp, okp, w);
        SMOOTH_ADD(zp, okp, w + 1);
        SMOOTH_ADD(zp, okp, w + 2);
        SMOOTH_ADD(zp, okp, 2 * w);
        SMOOTH_ADD(zp, okp, 2 * w + 1);
        SMOOTH_ADD(zp, okp, 2 * w + 2);
    } else {
        /* the neighbours inside the image, row by row */
        const int r0 = r > 0 ? -1 : 0, r1 = r < h - 1 ? 1 : 0, c0 = c > 0 ? -1 : 0, c1 = c < w - 1 ? 1 : 0;
        for (int dr = r0; dr <= r1; dr++) {
            const double *zr = z + (r + dr) * w + c;
            const uint8_t *okr = ok + (r + dr) * w + c;
            for (int dc = c0; dc <= c1; dc++)
                SMOOTH_ADD(zr, okr, dc);
        }
    }
#undef SMOOTH_ADD
    return total / (count > 1 ? (double)count : 1.0);
}

static PyObject *py_smooth_at(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "_perceived.smooth_at: expected 8 arguments, got %zd", nargs);
        return NULL;
    }
    const Py_ssize_t h = PyLong_AsSsize_t(args[2]), w = PyLong_AsSsize_t(args[3]);
    const double gate = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer bz, bv, br, bc, bo;
    Py_buffer *held[5] = {&bz, &bv, &br, &bc, &bo};
    PyObject *src[5] = {args[0], args[1], args[4], args[5], args[7]};
    PyObject *res = NULL;
    const int n_held = get_all(src, held, 5);
    if (n_held < 5)
        goto done;
    const Py_ssize_t n = br.len / (Py_ssize_t)sizeof(int64_t);
    if (bz.itemsize != 8 || bv.itemsize != 1 || br.itemsize != 8 || bc.itemsize != 8 || bo.itemsize != 8 ||
        h < 1 || w < 1 || bz.len != h * w * (Py_ssize_t)sizeof(double) || bv.len != h * w ||
        br.len != n * (Py_ssize_t)sizeof(int64_t) || bc.len != br.len || bo.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "_perceived.smooth_at: z must be (h, w) float64, valid (h, w) bytes, rows and "
                                          "cols (n,) int64, out (n,) float64");
        goto done;
    }
    const double *z = (const double *)bz.buf;
    const uint8_t *ok = (const uint8_t *)bv.buf;
    const int64_t *rows = (const int64_t *)br.buf, *cols = (const int64_t *)bc.buf;
    double *out = (double *)bo.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        if (rows[k] < 0 || rows[k] >= h || cols[k] < 0 || cols[k] >= w) {
            PyErr_SetString(PyExc_IndexError, "_perceived.smooth_at: a pixel lies outside the image");
            goto done;
        }
    }
    for (Py_ssize_t k = 0; k < n; k++)
        out[k] = smooth_pixel(z, ok, h, w, (Py_ssize_t)rows[k], (Py_ssize_t)cols[k], gate);
    Py_INCREF(Py_None);
    res = Py_None;
done:
    release_all(held, n_held);
    return res;
}

/* near_any(points, shapes, out): out[k] set to 1 (left as it is otherwise) for each point k (points: (n, 3) float64)
 * within its margin of one of the shapes (shapes: (m, NEAR_ROW) float64, one row a shape, packed by perceived.py's
 * _shape_rows): kind (0 a box, 1 a cylinder along its z, 2 a sphere), the rotation R of its frame in W (row major), its
 * origin t in W, its dimensions (a box's half sizes; a cylinder's radius and half length; a sphere's radius), the
 * offset of a box's centre in its frame (a mesh taken by its vertices' box), the margin, and the reach (a sphere about
 * t holding every point within the margin of the shape: a cull only, widened by the packer). The signed distance is
 * shape_distance's (perceived.py) by its operations in its order: the point in the shape's frame as the sum over i of
 * (p_i - t_i) R_ij, then a box's max(|p| - h, 0) squared and summed x, y then z, its root plus the largest of
 * |p| - h capped at 0; a cylinder's radial and axial excess by hypot; a sphere's distance from the centre. The frame
 * change is not BLAS's (numpy's product may fuse or order its three terms otherwise), so a point whose distance
 * lies within rounding (about 1e-16 m) of its margin may be judged otherwise than numpy's; no other. */
#define NEAR_ROW 21

static PyObject *py_near_any(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "_perceived.near_any: expected 3 arguments, got %zd", nargs);
        return NULL;
    }
    Py_buffer bp, bs, bo;
    Py_buffer *held[3] = {&bp, &bs, &bo};
    PyObject *res = NULL;
    const int n_held = get_all(args, held, 3);
    if (n_held < 3)
        goto done;
    const Py_ssize_t n = bo.len, m = bs.len / (Py_ssize_t)(NEAR_ROW * sizeof(double));
    if (bp.itemsize != 8 || bs.itemsize != 8 || bo.itemsize != 1 || bp.len != n * 3 * (Py_ssize_t)sizeof(double) ||
        bs.len != m * NEAR_ROW * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "_perceived.near_any: points must be (n, 3) float64, shapes (m, 21) float64, "
                                          "out (n,) bool");
        goto done;
    }
    const double *P = (const double *)bp.buf, *S = (const double *)bs.buf;
    uint8_t *out = (uint8_t *)bo.buf;
    for (Py_ssize_t j = 0; j < m; j++) {
        const double kind = S[j * NEAR_ROW];
        if (kind != 0.0 && kind != 1.0 && kind != 2.0) {
            PyErr_SetString(PyExc_ValueError, "_perceived.near_any: a shape's kind must be 0, 1 or 2");
            goto done;
        }
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        if (out[k])
            continue;
        const double x = P[3 * k], y = P[3 * k + 1], zz = P[3 * k + 2];
        for (Py_ssize_t j = 0; j < m; j++) {
            const double *s = S + j * NEAR_ROW;
            const double q0 = x - s[10], q1 = y - s[11], q2 = zz - s[12], reach = s[20];
            if (q0 > reach || q0 < -reach || q1 > reach || q1 < -reach || q2 > reach || q2 < -reach)
                continue;
            if (q0 * q0 + q1 * q1 + q2 * q2 > reach * reach)
                continue;
            const double *R = s + 1;
            double p0 = q0 * R[0] + q1 * R[3] + q2 * R[6];
            double p1 = q0 * R[1] + q1 * R[4] + q2 * R[7];
            double p2 = q0 * R[2] + q1 * R[5] + q2 * R[8];
            double d;
            if (s[0] == 2.0) {
                d = sqrt(p0 * p0 + p1 * p1 + p2 * p2) - s[13];
            } else if (s[0] == 1.0) {
                const double radial = sqrt(p0 * p0 + p1 * p1) - s[13], axial = fabs(p2) - s[14];
                const double outside = hypot(radial > 0.0 ? radial : 0.0, axial > 0.0 ? axial : 0.0);
                const double inner = radial > axial ? radial : axial;
                d = outside + (inner < 0.0 ? inner : 0.0);
            } else {
                p0 -= s[16];
                p1 -= s[17];
                p2 -= s[18];
                const double e0 = fabs(p0) - s[13], e1 = fabs(p1) - s[14], e2 = fabs(p2) - s[15];
                const double o0 = e0 > 0.0 ? e0 : 0.0, o1 = e1 > 0.0 ? e1 : 0.0, o2 = e2 > 0.0 ? e2 : 0.0;
                double sum = o0 * o0 + o1 * o1;
                sum += o2 * o2;
                double inner = e0 > e1 ? e0 : e1;
                inner = inner > e2 ? inner : e2;
                d = sqrt(sum) + (inner < 0.0 ? inner : 0.0);
            }
            if (d <= s[19]) {
                out[k] = 1;
                break;
            }
        }
    }
    Py_INCREF(Py_None);
    res = Py_None;
done:
    release_all(held, n_held);
    return res;
}

/* disk_clear(d, rows, cols, radius, z, tol, out): out[k] = 1 where every pixel of the disk dx^2 + dy^2 <= r^2
 * (r = radius[k]) round pixel (rows[k], cols[k]) of the image d (h, w float64, C order; 0 where no reading) reads
 * beyond z[k] by more than tol: d - z[k] > tol at each (the least of the disk minus z, as rounding to doubles is
 * monotonic: the same verdict as unseen_refine's disk minimum); 0 otherwise, or where the disk leaves the image.
 * Stops at the first pixel that is not beyond. */
static PyObject *py_disk_clear(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "_perceived.disk_clear: expected 9 arguments, got %zd", nargs);
        return NULL;
    }
    const Py_ssize_t h = PyLong_AsSsize_t(args[1]), w = PyLong_AsSsize_t(args[2]);
    const double tol = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer bd, br, bc, brad, bz, bo;
    Py_buffer *held[6] = {&bd, &br, &bc, &brad, &bz, &bo};
    PyObject *src[6] = {args[0], args[3], args[4], args[5], args[6], args[8]};
    PyObject *res = NULL;
    const int n_held = get_all(src, held, 6);
    if (n_held < 6)
        goto done;
    const Py_ssize_t n = bo.len;
    if (bd.itemsize != 8 || br.itemsize != 8 || bc.itemsize != 8 || brad.itemsize != 8 || bz.itemsize != 8 ||
        bo.itemsize != 1 || h < 1 || w < 1 || bd.len != h * w * (Py_ssize_t)sizeof(double) ||
        br.len != n * (Py_ssize_t)sizeof(int64_t) || bc.len != br.len || brad.len != br.len ||
        bz.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "_perceived.disk_clear: d must be (h, w) float64, rows, cols and radius (n,) "
                                          "int64, z (n,) float64, out (n,) bool");
        goto done;
    }
    const double *d = (const double *)bd.buf, *z = (const double *)bz.buf;
    const int64_t *rows = (const int64_t *)br.buf, *cols = (const int64_t *)bc.buf, *rad = (const int64_t *)brad.buf;
    uint8_t *out = (uint8_t *)bo.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        const int64_t r = rad[k], r0 = rows[k], c0 = cols[k];
        const double zk = z[k];
        int clear = r >= 0 && r <= 4096 && r0 - r >= 0 && r0 + r < h && c0 - r >= 0 && c0 + r < w;
        for (int64_t dy = -r; clear && dy <= r; dy++) {
            const int64_t left = r * r - dy * dy;
            int64_t half = (int64_t)sqrt((double)left);
            while (half * half > left)
                half--;
            while ((half + 1) * (half + 1) <= left)
                half++;
            const double *row = d + (r0 + dy) * w + c0;
            for (int64_t dx = -half; dx <= half; dx++)
                if (!(row[dx] - zk > tol)) {
                    clear = 0;
                    break;
                }
        }
        out[k] = (uint8_t)clear;
    }
    Py_INCREF(Py_None);
    res = Py_None;
done:
    release_all(held, n_held);
    return res;
}

/* merge_runs(lo, hi, follows, factor, out_lo, out_hi, head, tail) -> m: perceived.py's _merge_runs walk. Boxes (lo,
 * hi: (n, 3) float64) in chains: box k starts a chain unless follows[k] (one byte a box; follows[0] is read as 0).
 * Along each chain the boxes are joined into the box so far while the joined box's volume is at most factor times
 * the volume of the boxes it replaces (their running sum, in the chain's order); a box that does not join ends the
 * box so far and starts the next. Writes the m merged boxes in the order of their first boxes (out_lo, out_hi (n, 3),
 * the first m rows), the first and last box of each (head, tail (n,) int64). The numpy walk's operations in its
 * order: a volume is ((x1 - x0) * (y1 - y0)) * (z1 - z0), a joined box the coordinate-wise min and max, the running
 * sum vol + v; so the same numbers. */
static double box_volume(const double *a, const double *b)
{
    return (b[0] - a[0]) * (b[1] - a[1]) * (b[2] - a[2]);
}

static PyObject *py_merge_runs(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "_perceived.merge_runs: expected 8 arguments, got %zd", nargs);
        return NULL;
    }
    const double factor = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer blo, bhi, bf, bol, boh, bhd, btl;
    Py_buffer *held[7] = {&blo, &bhi, &bf, &bol, &boh, &bhd, &btl};
    PyObject *src[7] = {args[0], args[1], args[2], args[4], args[5], args[6], args[7]};
    PyObject *res = NULL;
    /* get_all asks only the last for a writable buffer: the outputs are checked here */
    const int n_held = get_all(src, held, 7);
    if (n_held < 7)
        goto done;
    const Py_ssize_t n = bf.len;
    if (blo.itemsize != 8 || bhi.itemsize != 8 || bf.itemsize != 1 || bol.itemsize != 8 || boh.itemsize != 8 ||
        bhd.itemsize != 8 || btl.itemsize != 8 || blo.len != n * 3 * (Py_ssize_t)sizeof(double) ||
        bhi.len != blo.len || bol.len != blo.len || boh.len != blo.len || bhd.len != n * (Py_ssize_t)sizeof(int64_t) ||
        btl.len != bhd.len || bol.readonly || boh.readonly || bhd.readonly) {
        PyErr_SetString(PyExc_ValueError, "_perceived.merge_runs: lo, hi (n, 3) float64, follows (n,) bool, out_lo, "
                                          "out_hi (n, 3) float64 and head, tail (n,) int64, writable");
        goto done;
    }
    const double *lo = (const double *)blo.buf, *hi = (const double *)bhi.buf;
    const uint8_t *follows = (const uint8_t *)bf.buf;
    double *olo = (double *)bol.buf, *ohi = (double *)boh.buf;
    int64_t *head = (int64_t *)bhd.buf, *tail = (int64_t *)btl.buf;
    Py_ssize_t m = -1;
    double vol = 0.0;
    for (Py_ssize_t k = 0; k < n; k++) {
        const double *c = lo + 3 * k, *d = hi + 3 * k;
        const double v = box_volume(c, d);
        if (k > 0 && follows[k]) {
            double a[3], b[3];
            for (int i = 0; i < 3; i++) {
                a[i] = olo[3 * m + i] < c[i] ? olo[3 * m + i] : c[i];
                b[i] = ohi[3 * m + i] > d[i] ? ohi[3 * m + i] : d[i];
            }
            if (box_volume(a, b) <= factor * (vol + v)) {
                for (int i = 0; i < 3; i++) {
                    olo[3 * m + i] = a[i];
                    ohi[3 * m + i] = b[i];
                }
                vol = vol + v;
                tail[m] = k;
                continue;
            }
        }
        m++;
        for (int i = 0; i < 3; i++) {
            olo[3 * m + i] = c[i];
            ohi[3 * m + i] = d[i];
        }
        vol = v;
        head[m] = tail[m] = k;
    }
    res = PyLong_FromSsize_t(m + 1);
done:
    release_all(held, n_held);
    return res;
}

static PyMethodDef methods[] = {
    {"smooth_at", (PyCFunction)(void (*)(void))py_smooth_at, METH_FASTCALL,
     "smooth_at(z, valid, h, w, rows, cols, gate, out) -> None. The gated 3 x 3 mean of a depth image at pixels."},
    {"near_any", (PyCFunction)(void (*)(void))py_near_any, METH_FASTCALL,
     "near_any(points, shapes, out) -> None. Marks in out the points within their margin of any of the shapes."},
    {"disk_clear", (PyCFunction)(void (*)(void))py_disk_clear, METH_FASTCALL,
     "disk_clear(d, h, w, rows, cols, radius, z, tol, out) -> None. Whether each disk of pixels reads beyond z + tol."},
    {"merge_runs", (PyCFunction)(void (*)(void))py_merge_runs, METH_FASTCALL,
     "merge_runs(lo, hi, follows, factor, out_lo, out_hi, head, tail) -> m. Chains of boxes merged while compact."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_perceived", "The compiled loops of the perceived world's build.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__perceived(void) { return PyModule_Create(&module); }

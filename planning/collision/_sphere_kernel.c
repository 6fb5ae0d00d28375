/*
 * kejia_arm.planning.collision._sphere_kernel - the compiled sphere filter of the collision model.
 *
 * One Model object holds the arm's spheres and the scene's obstacles, packed by
 * planning/collision/kernel_pack.py. For a configuration it runs the D-H forward kinematics
 * (the operations of system/kinematics/_kinematics.c, in the same order, so the frames are
 * the same numbers), places the spheres and sorts the configuration into one of three:
 *
 *   FREE    every checked pair is cleared by the outer spheres (whose union contains each
 *           geometry, radii widened by the culling margin);
 *   HIT     an inner sphere (contained in its geometry, radius narrowed by a margin) reaches
 *           into an obstacle or into an inner sphere of a checked self pair, or two boxes inside
 *           the shapes overlap: the geometries overlap by more than the margin, so FCL would
 *           report the collision too;
 *   UNSURE  anything else: the caller asks FCL about the pairs left open.
 *
 * A pair the spheres leave open is tried, one lane at a time, by the shapes themselves: a box,
 * cylinder or sphere has an exact support function, so any axis along which the two are apart
 * clears the pair (the axes tried: both shapes' axes, their cross products, the line between the
 * closest points of their core segments and between their centres); boxes inside both shapes
 * (a cylinder's inscribed square prism, a sphere's inscribed cube) that no axis separates make
 * it a HIT.
 *
 * Order of the tests: each link's coarse sphere (containing its outer spheres) against an
 * obstacle first, the link's spheres only where it is near; obstacles beyond the arm's reach
 * are dropped by the packer, and above GRID_MIN_OBSTACLES a uniform grid over the obstacles'
 * bounds gives each link only those near its coarse sphere (the broad phase: cells twice the median
 * obstacle's largest edge, 0.06 to 0.15 m; a link hanging from the mount frame, whose ball never
 * moves, has its candidates looked up once, when the grid is made, and cut to those its ball is near
 * at their first use). Configurations are taken four at a time ("lanes"); the lane code
 * is compiled twice, for AVX2 and for plain scalar code, from the same source (the file
 * includes itself), with the same arithmetic (no contraction into FMA: -ffp-contract=off),
 * so both give the same bits and the same verdicts. The AVX2 copy is chosen at run time when
 * the CPU has it (set_avx2(False) forces the scalar copy).
 *
 * An edge (a straight joint-space segment) is checked in one call: its states are visited
 * end first, then by halving (the middle, the quarters, ...), so a collision is met early;
 * a HIT ends the call; UNSURE states are collected for FCL. Two sampling rules: the motion
 * validator's (states k/n, k = 1..n, n = ceil(max |dq| / step)) and the dense re-check
 * (k = 0..n with joint steps <= the joint step and every point of the arm moving <= the
 * Cartesian step, from the bound sum_j |dq_j| rho_j on a point's displacement).
 */
#ifndef SK_LANE_PASS
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#if defined(__x86_64__) || defined(__i386__)
#define SK_X86 1
#include <immintrin.h>
#endif
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define NJ 6
#define NF 7 /* frames: 0 = the mount frame B, 1..6 = D-H frames */
#define W 4  /* lanes */
#define FK_PACK_LEN 108
#define MAX_GEOMS 63
#define GRID_MIN_OBSTACLES 24
#define GRID_MAX_CELLS 48 /* per axis */
#define GRID_MIN_CELL 0.15 /* m: about a link's coarse ball */
#define GRID_SMALL_CELL 0.06 /* m: the smallest cell, for scenes of many small obstacles (a perceived world's boxes) */
static double grid_small_cell = GRID_SMALL_CELL; /* set_small_cell changes it (measurement) */

enum { V_FREE = 0, V_HIT = 1, V_UNSURE = 2, V_SKIPPED = 3 };

typedef struct {
    int frame;
    double c[3];
    double r2; /* squared radius */
    double r;
} Ball;

typedef struct {
    int link, s0, s1, t0, t1; /* outer spheres [s0, s1), inner spheres [t0, t1) */
    double R[9], t[3];        /* its box in the frame it hangs from (rotation row-major, centre) */
    double eo[3], ei[3];      /* half sizes of a box containing it, and of one inside it (0: none) */
    double cap, caph;         /* cap > 0: inside the capsule of radius cap about its z axis, |z| <= caph */
    double sc[3], sh[3];      /* a box in that frame containing its outer spheres: centre, half sizes (widened) */
} Geom;
/* each geometry also has a ball around its outer spheres (Model.gball), tested before them */

typedef struct {
    int g0, g1; /* its geometries [g0, g1) */
    uint64_t gbits;
    int frame;              /* the frame its spheres hang from (-1: not all from one) */
    double bc[3], bh[3];    /* a box in that frame containing its outer spheres: centre, half sizes */
} Link;

typedef struct {
    int kind;       /* 0 box, 1 cylinder (axis z), 2 sphere, 3 box for the outer test only (a mesh's bounds) */
    double R[9], p[3], h[3];
    int64_t index;  /* index in the caller's environment list */
    double c[3];    /* the obstacle frame's origin in B (its axes in B are the rows of R) */
    double eo[3], ei[3];
    double cap, caph; /* as Geom's */
    double blo[3], bhi[3]; /* bounds in B of its containing box (eo), widened for the rounding */
    uint64_t skip;  /* geometries not checked against it (allowed touches) */
} Obstacle;

typedef struct {
    PyObject_HEAD
    double fk[FK_PACK_LEN];
    int S, T, G, K, E, P, n_env;
    Ball *outer, *inner, *coarse, *gball;
    Geom *geom;
    Link *link;
    Obstacle *obs;
    int (*pair)[2];
    double rho[NJ];
    /* results of the last call */
    int64_t *keys;
    Py_ssize_t n_keys, cap_keys;
    double *unsure;
    Py_ssize_t n_unsure, cap_unsure;
    int record;
    long long checked; /* configurations looked at, all calls */
    void *scratch;     /* the Block of the calls (made with the model) */
    /* the broad phase: a uniform grid over the obstacles' bounds in B (used above GRID_MIN_OBSTACLES) */
    int grid_on, gn[3];
    double glo[3], gcell;
    int *gstart, *gitems; /* cell c holds gitems[gstart[c] .. gstart[c + 1]) */
    float *gbound;        /* per cell: bounds (lo xyz, hi xyz, rounded outwards) of its obstacles' bounds within it */
    int *stamp, stamp_now, *cand;
    /* per link whose coarse ball hangs from B (it never moves): the grid's candidates, found once (NULL: none),
     * cut at their first use to those the ball is near (the same in every lane and every configuration) */
    int **fixed_cand, *fixed_n;
    unsigned char *fixed_cut;
} Model;

/* Placed sphere centres of one block of W configurations, lanes innermost. */
typedef struct {
    double F[NF][12][W];
    double *oc;   /* S x 3 x W */
    double *ic;   /* T x 3 x W */
    double *cc;   /* K x 3 x W */
    double *gc;   /* G x 3 x W */
    unsigned char *link_placed, *inner_placed;
    /* per geometry whose box bounds were placed (gbox_placed): the bounds in B of its outer spheres' box, per lane */
    double glo[MAX_GEOMS + 1][3][W], ghi[MAX_GEOMS + 1][3][W];
    unsigned char gbox_placed[MAX_GEOMS + 1];
} Block;

static int use_avx2 = 0;
/* 0: every configuration the shapes do not clear goes to FCL, collisions included (set_claims) */
static int claim_hits = 1;

/* ------------------------------------------------------------------------ FK (as _kinematics.c) */

static inline void rigid_mul(const double *A, const double *B, double *out)
{
    for (int r = 0; r < 3; r++) {
        const double x = A[4 * r], y = A[4 * r + 1], z = A[4 * r + 2];
        out[4 * r + 0] = x * B[0] + y * B[4] + z * B[8];
        out[4 * r + 1] = x * B[1] + y * B[5] + z * B[9];
        out[4 * r + 2] = x * B[2] + y * B[6] + z * B[10];
        out[4 * r + 3] = x * B[3] + y * B[7] + z * B[11] + A[4 * r + 3];
    }
}

static inline void apply_joint(double *M, double theta, double d)
{
    const double c = cos(theta), s = sin(theta);
    for (int r = 0; r < 3; r++) {
        const double m0 = M[4 * r], m1 = M[4 * r + 1], m2 = M[4 * r + 2];
        M[4 * r + 0] = c * m0 + s * m1;
        M[4 * r + 1] = c * m1 - s * m0;
        M[4 * r + 3] += d * m2;
    }
}

/* D-H frames 1..6 (rows 0..2, 6 x 12) of one configuration. */
static void fk_frames6(const double *P, const double *q, double *F)
{
    double M[12], tmp[12];
    memcpy(M, P, sizeof(M));
    for (int i = 0; i < NJ; i++) {
        rigid_mul(M, P + 12 + 12 * i, tmp);
        apply_joint(tmp, q[i] + P[90 + i], P[84 + i]);
        memcpy(M, tmp, sizeof(M));
        memcpy(F + 12 * i, M, sizeof(M));
    }
}

static inline int finite6(const double *q)
{
    for (int i = 0; i < NJ; i++)
        if (!isfinite(q[i]))
            return 0;
    return 1;
}

/* The frames of up to W configurations into the block (unused lanes repeat lane 0). */
static void block_frames(const Model *m, Block *b, const double (*q)[NJ], int nl)
{
    double F6[NJ * 12];
    static const double eye[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    for (int l = 0; l < nl; l++) {
        fk_frames6(m->fk, q[l], F6);
        for (int k = 0; k < 12; k++) {
            b->F[0][k][l] = eye[k];
            for (int f = 1; f < NF; f++)
                b->F[f][k][l] = F6[12 * (f - 1) + k];
        }
    }
    for (int l = nl; l < W; l++)
        for (int f = 0; f < NF; f++)
            for (int k = 0; k < 12; k++)
                b->F[f][k][l] = b->F[f][k][0];
}

static int push_key(Model *m, int64_t key)
{
    if (m->n_keys == m->cap_keys) {
        Py_ssize_t cap = m->cap_keys ? 2 * m->cap_keys : 64;
        int64_t *k = realloc(m->keys, (size_t)cap * sizeof(int64_t));
        if (!k)
            return -1;
        m->keys = k;
        m->cap_keys = cap;
    }
    m->keys[m->n_keys++] = key;
    return 0;
}

static int push_unsure(Model *m, const double *q)
{
    if (m->n_unsure == m->cap_unsure) {
        Py_ssize_t cap = m->cap_unsure ? 2 * m->cap_unsure : 16;
        double *u = realloc(m->unsure, (size_t)cap * NJ * sizeof(double));
        if (!u)
            return -1;
        m->unsure = u;
        m->cap_unsure = cap;
    }
    memcpy(m->unsure + NJ * m->n_unsure++, q, NJ * sizeof(double));
    return 0;
}

/* ------------------------------------------------------------------------ the shapes, one lane at a time
 *
 * Where the spheres leave a pair open, the two shapes are tried themselves (scalar code, shared by
 * both lane passes): apart along some axis by their exact support functions clears the pair; a
 * point BOX_INNER_MARGIN deep in both, or two boxes inside them (a cylinder's inscribed square
 * prism, a sphere's inscribed cube) that overlap when shrunk by BOX_INNER_MARGIN, make it a
 * collision. */
#define BOX_CLEAR_MARGIN 1e-6
#define BOX_INNER_MARGIN 1e-5

typedef struct {
    double c[3];
    double u[3][3]; /* axis i in B */
    double e[3];
} Obb;

/* Separated along one of the 15 axes of the separating-axis test, the half sizes shrunk by `shrink`;
 * the slack is in favour of separation and near-parallel edge axes are left out, so that "not
 * separated" (the boxes overlap) is claimed only where the face axes and the well-conditioned edge
 * axes all fail to separate. */
static __attribute__((noinline)) int obb_separated(const Obb *A, const Obb *B, double shrink)
{
    double ea[3], eb[3], R[3][3], AR[3][3], t[3], d[3];
    for (int i = 0; i < 3; i++) {
        ea[i] = A->e[i] - shrink;
        eb[i] = B->e[i] - shrink;
        if (ea[i] <= 0.0 || eb[i] <= 0.0)
            return 1;
    }
    const double slack = -1e-12;
    for (int i = 0; i < 3; i++) {
        d[i] = B->c[i] - A->c[i];
        for (int j = 0; j < 3; j++) {
            R[i][j] = A->u[i][0] * B->u[j][0] + A->u[i][1] * B->u[j][1] + A->u[i][2] * B->u[j][2];
            AR[i][j] = fabs(R[i][j]);
        }
    }
    for (int i = 0; i < 3; i++)
        t[i] = d[0] * A->u[i][0] + d[1] * A->u[i][1] + d[2] * A->u[i][2];
    for (int i = 0; i < 3; i++) {
        const double rb = eb[0] * AR[i][0] + eb[1] * AR[i][1] + eb[2] * AR[i][2];
        if (fabs(t[i]) > ea[i] + rb + slack)
            return 1;
    }
    for (int j = 0; j < 3; j++) {
        const double ra = ea[0] * AR[0][j] + ea[1] * AR[1][j] + ea[2] * AR[2][j];
        if (fabs(t[0] * R[0][j] + t[1] * R[1][j] + t[2] * R[2][j]) > ra + eb[j] + slack)
            return 1;
    }
    for (int i = 0; i < 3; i++) {
        const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
        for (int j = 0; j < 3; j++) {
            const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            const double len2 = 1.0 - R[i][j] * R[i][j]; /* |A_i x B_j|^2 */
            if (len2 < 1e-12)
                continue;
            const double ra = ea[i1] * AR[i2][j] + ea[i2] * AR[i1][j];
            const double rb = eb[j1] * AR[i][j2] + eb[j2] * AR[i][j1];
            const double tl = fabs(t[i2] * R[i1][j] - t[i1] * R[i2][j]);
            if (tl > ra + rb + slack * sqrt(len2))
                return 1;
        }
    }
    return 0;
}

/* The closest points of two segments p0 + s (p1 - p0) and q0 + t (q1 - q0) (where the segments are nearly
 * parallel, a pair close to it: the line through them is only a candidate separating axis). */
static void segment_closest(const double *p0, const double *p1, const double *q0, const double *q1, double *cp,
                            double *cq)
{
    double d1[3], d2[3], r[3];
    for (int i = 0; i < 3; i++) {
        d1[i] = p1[i] - p0[i];
        d2[i] = q1[i] - q0[i];
        r[i] = p0[i] - q0[i];
    }
    const double a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
    const double e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    const double f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2];
    double s = 0.0, t = 0.0;
    if (a <= 1e-30 && e <= 1e-30) {
        s = t = 0.0;
    } else if (a <= 1e-30) {
        t = f / e;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
    } else {
        const double c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2];
        if (e <= 1e-30) {
            s = -c / a;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        } else {
            const double b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
            const double den = a * e - b * b;
            if (den > 1e-12 * a * e) {
                s = (b * f - c * e) / den;
                s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
            }
            t = (b * s + f) / e;
            if (t < 0.0) {
                t = 0.0;
                s = -c / a;
                s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
            } else if (t > 1.0) {
                t = 1.0;
                s = (b - c) / a;
                s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
            }
        }
    }
    for (int i = 0; i < 3; i++) {
        cp[i] = p0[i] + d1[i] * s;
        cq[i] = q0[i] + d2[i] * t;
    }
}

/* A convex shape for the clearing test: a box (centre, axes, half sizes) grown by a disk of radius rho
 * across its third axis and by a ball of radius sigma: a box is itself, a cylinder the segment along its
 * axis grown by a disk, a sphere a point grown by a ball. Its support along d is exact. */
typedef struct {
    Obb b;
    double rho, sigma;
} Round;

static inline double round_reach(const Round *R, const double *d, double dd)
{
    const double p0 = d[0] * R->b.u[0][0] + d[1] * R->b.u[0][1] + d[2] * R->b.u[0][2];
    const double p1 = d[0] * R->b.u[1][0] + d[1] * R->b.u[1][1] + d[2] * R->b.u[1][2];
    const double p2 = d[0] * R->b.u[2][0] + d[1] * R->b.u[2][1] + d[2] * R->b.u[2][2];
    double h = R->b.e[0] * fabs(p0) + R->b.e[1] * fabs(p1) + R->b.e[2] * fabs(p2);
    if (R->rho > 0.0) {
        const double across = dd - p2 * p2;
        h += R->rho * sqrt(across > 0.0 ? across : 0.0);
    }
    if (R->sigma > 0.0)
        h += R->sigma * sqrt(dd);
    return h;
}

/* d separates A and B by more than the clearing margin */
static inline int round_apart_along(const Round *A, const Round *B, const double *d)
{
    const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (dd < 1e-24)
        return 0;
    const double gap = fabs(d[0] * (B->b.c[0] - A->b.c[0]) + d[1] * (B->b.c[1] - A->b.c[1]) +
                            d[2] * (B->b.c[2] - A->b.c[2]));
    return gap - round_reach(A, d, dd) - round_reach(B, d, dd) > 2.0 * BOX_CLEAR_MARGIN * sqrt(dd);
}

/* Separated along one of: the six axes, their nine cross products, the line between the closest
 * points of the two core segments, the line between the centres. Each is a certificate (the supports
 * are exact), so the test is conservative whichever axis is tried. */
static __attribute__((noinline)) int rounds_apart(const Round *A, const Round *B)
{
    for (int i = 0; i < 3; i++)
        if (round_apart_along(A, B, A->b.u[i]) || round_apart_along(A, B, B->b.u[i]))
            return 1;
    double d[3];
    for (int i = 0; i < 3; i++)
        d[i] = B->b.c[i] - A->b.c[i];
    if (round_apart_along(A, B, d))
        return 1;
    double a0[3], a1[3], b0[3], b1[3];
    for (int i = 0; i < 3; i++) {
        a0[i] = A->b.c[i] - A->b.e[2] * A->b.u[2][i];
        a1[i] = A->b.c[i] + A->b.e[2] * A->b.u[2][i];
        b0[i] = B->b.c[i] - B->b.e[2] * B->b.u[2][i];
        b1[i] = B->b.c[i] + B->b.e[2] * B->b.u[2][i];
    }
    double pa[3], pb[3];
    segment_closest(a0, a1, b0, b1, pa, pb);
    for (int i = 0; i < 3; i++)
        d[i] = pb[i] - pa[i];
    if (round_apart_along(A, B, d))
        return 1;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            const double *x = A->b.u[i], *y = B->b.u[j];
            d[0] = x[1] * y[2] - x[2] * y[1];
            d[1] = x[2] * y[0] - x[0] * y[2];
            d[2] = x[0] * y[1] - x[1] * y[0];
            if (round_apart_along(A, B, d))
                return 1;
        }
    return 0;
}

/* the clearing shape of a geometry or obstacle from its box and capsule (cap > 0: a cylinder if caph > 0,
 * else a sphere) */
static inline void round_of(const Obb *box, double cap, double caph, Round *R)
{
    R->b = *box;
    R->rho = R->sigma = 0.0;
    if (cap > 0.0) {
        R->b.e[0] = R->b.e[1] = 0.0;
        R->b.e[2] = caph;
        if (caph > 0.0)
            R->rho = cap;
        else
            R->sigma = cap;
    }
}

/* The true shape as a Round (a box's own half sizes, a cylinder's or sphere's capsule); 0 if there is
 * none to claim a collision with (a mesh's bounds). */
static inline int solid_of(const Obb *box, const double *ei, double cap, double caph, Round *R)
{
    R->b = *box;
    R->rho = R->sigma = 0.0;
    if (cap > 0.0) {
        R->b.e[0] = R->b.e[1] = 0.0;
        R->b.e[2] = caph;
        if (caph > 0.0)
            R->rho = cap;
        else
            R->sigma = cap;
        return 1;
    }
    memcpy(R->b.e, ei, sizeof(R->b.e));
    return ei[0] > 0.0;
}

/* x lies inside the shape, at least `depth` from its surface */
static inline int solid_holds(const Round *R, const double *x, double depth)
{
    double p[3];
    for (int i = 0; i < 3; i++)
        p[i] = (x[0] - R->b.c[0]) * R->b.u[i][0] + (x[1] - R->b.c[1]) * R->b.u[i][1] + (x[2] - R->b.c[2]) * R->b.u[i][2];
    if (R->sigma > 0.0)
        return p[0] * p[0] + p[1] * p[1] + p[2] * p[2] <= (R->sigma - depth) * (R->sigma - depth) && R->sigma > depth;
    if (R->rho > 0.0)
        return R->rho > depth && p[0] * p[0] + p[1] * p[1] <= (R->rho - depth) * (R->rho - depth) &&
               fabs(p[2]) <= R->b.e[2] - depth;
    return fabs(p[0]) <= R->b.e[0] - depth && fabs(p[1]) <= R->b.e[1] - depth && fabs(p[2]) <= R->b.e[2] - depth;
}

/* the point of the shape, shrunk by `in`, nearest x */
static inline void solid_clamp(const Round *R, const double *x, double *out, double in)
{
    double p[3];
    for (int i = 0; i < 3; i++)
        p[i] = (x[0] - R->b.c[0]) * R->b.u[i][0] + (x[1] - R->b.c[1]) * R->b.u[i][1] + (x[2] - R->b.c[2]) * R->b.u[i][2];
    if (R->sigma > 0.0) {
        const double r = R->sigma - in > 0.0 ? R->sigma - in : 0.0;
        const double n = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        const double k = n > r ? r / n : 1.0;
        p[0] *= k, p[1] *= k, p[2] *= k;
    } else if (R->rho > 0.0) {
        const double r = R->rho - in > 0.0 ? R->rho - in : 0.0, h = R->b.e[2] - in > 0.0 ? R->b.e[2] - in : 0.0;
        const double n = sqrt(p[0] * p[0] + p[1] * p[1]);
        const double k = n > r ? r / n : 1.0;
        p[0] *= k, p[1] *= k;
        p[2] = p[2] > h ? h : (p[2] < -h ? -h : p[2]);
    } else {
        for (int i = 0; i < 3; i++) {
            const double h = R->b.e[i] - in > 0.0 ? R->b.e[i] - in : 0.0;
            p[i] = p[i] > h ? h : (p[i] < -h ? -h : p[i]);
        }
    }
    for (int r = 0; r < 3; r++)
        out[r] = R->b.c[r] + p[0] * R->b.u[0][r] + p[1] * R->b.u[1][r] + p[2] * R->b.u[2][r];
}

/* A point found inside both shapes, BOX_INNER_MARGIN deep in each: they overlap (a certificate, however
 * the point was found). The search: alternating projections onto the two shapes shrunk by twice that
 * depth (they meet in the common part where there is one), from either centre. */
#define SHARE_ROUNDS 12
static __attribute__((noinline)) int solids_share_point(const Round *A, const Round *B)
{
    const double in = 2.0 * BOX_INNER_MARGIN;
    for (int start = 0; start < 2; start++) {
        double x[3], y[3];
        memcpy(x, start ? A->b.c : B->b.c, sizeof(x));
        for (int k = 0; k < SHARE_ROUNDS; k++) {
            solid_clamp(start ? B : A, x, y, in);
            if (solid_holds(A, y, BOX_INNER_MARGIN) && solid_holds(B, y, BOX_INNER_MARGIN))
                return 1;
            solid_clamp(start ? A : B, y, x, in);
            if (solid_holds(A, x, BOX_INNER_MARGIN) && solid_holds(B, x, BOX_INNER_MARGIN))
                return 1;
        }
    }
    return 0;
}

/* the box of geometry g in lane l of the block */
static void obb_of_geom(const Geom *g, const double (*F)[W], int l, const double *e, Obb *o)
{
    for (int r = 0; r < 3; r++) {
        const double p0 = F[4 * r][l], p1 = F[4 * r + 1][l], p2 = F[4 * r + 2][l];
        o->c[r] = p0 * g->t[0] + p1 * g->t[1] + p2 * g->t[2] + F[4 * r + 3][l];
        for (int i = 0; i < 3; i++)
            o->u[i][r] = p0 * g->R[i] + p1 * g->R[3 + i] + p2 * g->R[6 + i];
    }
    memcpy(o->e, e, sizeof(o->e));
}

static void obb_of_obstacle(const Obstacle *ob, const double *e, Obb *o)
{
    memcpy(o->c, ob->c, sizeof(o->c));
    for (int i = 0; i < 3; i++)
        for (int r = 0; r < 3; r++)
            o->u[i][r] = ob->R[3 * i + r];
    memcpy(o->e, e, sizeof(o->e));
}

/* Lanes of `open` (geometry g against obstacle o) the boxes decide: cleared ones leave *open, overlapping
 * ones move to *hitm. */
static void boxes_env(const Model *m, const Block *b, int g, const Obstacle *o, int *open, int *hitm);
static void boxes_self(const Model *m, const Block *b, int ga, int gb, int *open, int *hitm);

/* Obstacles whose bounds meet the box [lo, hi] (B), each once, into m->cand; returns how many. */
static int grid_query(Model *m, const double *lo, const double *hi)
{
    int a[3], z[3];
    for (int i = 0; i < 3; i++) {
        double fa = floor((lo[i] - m->glo[i]) / m->gcell), fz = floor((hi[i] - m->glo[i]) / m->gcell);
        if (fz < 0.0 || fa > (double)(m->gn[i] - 1))
            return 0;
        a[i] = fa < 0.0 ? 0 : (int)fa;
        z[i] = fz > (double)(m->gn[i] - 1) ? m->gn[i] - 1 : (int)fz;
    }
    if (++m->stamp_now == 0x7fffffff) {
        memset(m->stamp, 0, sizeof(int) * (size_t)m->E);
        m->stamp_now = 1;
    }
    int n = 0;
    for (int x = a[0]; x <= z[0]; x++)
        for (int y = a[1]; y <= z[1]; y++)
            for (int w = a[2]; w <= z[2]; w++) {
                const int c = (x * m->gn[1] + y) * m->gn[2] + w;
                if (m->gstart[c] == m->gstart[c + 1])
                    continue;
                const float *cb = m->gbound + 6 * c;
                if (cb[0] > hi[0] || cb[1] > hi[1] || cb[2] > hi[2] || cb[3] < lo[0] || cb[4] < lo[1] || cb[5] < lo[2])
                    continue;
                for (int i = m->gstart[c]; i < m->gstart[c + 1]; i++) {
                    const int e = m->gitems[i];
                    if (m->stamp[e] != m->stamp_now) {
                        m->stamp[e] = m->stamp_now;
                        m->cand[n++] = e;
                    }
                }
            }
    return n;
}

/* The lane code, twice. */
#define SK_LANE_PASS 1
#define SK(name) name##_scalar
#define SK_ATTR __attribute__((optimize("no-tree-vectorize")))
#include "_sphere_kernel.c"
#undef SK
#undef SK_ATTR
#undef SK_LANE_PASS

#ifdef SK_X86
#define SK_LANE_PASS 2
#define SK(name) name##_avx2
#define SK_ATTR __attribute__((target("avx2,fma")))
#include "_sphere_kernel.c"
#undef SK
#undef SK_ATTR
#undef SK_LANE_PASS
#else
#define block_test_avx2 block_test_scalar
#endif

static void boxes_env(const Model *m, const Block *b, int g, const Obstacle *o, int *open, int *hitm)
{
    const Geom *G = &m->geom[g];
    const double(*F)[W] = b->F[m->outer[G->s0].frame];
    const int has_inner = G->ei[0] > 0.0 && o->ei[0] > 0.0;
    Obb A, B;
    for (int l = 0; l < W; l++) {
        if (!((*open >> l) & 1))
            continue;
        obb_of_geom(G, F, l, G->eo, &A);
        obb_of_obstacle(o, o->eo, &B);
        Round RA, RB;
        round_of(&A, G->cap, G->caph, &RA);
        round_of(&B, o->cap, o->caph, &RB);
        if (rounds_apart(&RA, &RB)) {
            *open &= ~(1 << l);
            continue;
        }
        Round SA, SB;
        if (solid_of(&A, G->ei, G->cap, G->caph, &SA) && solid_of(&B, o->ei, o->cap, o->caph, &SB) &&
            solids_share_point(&SA, &SB)) {
            *open &= ~(1 << l);
            *hitm |= 1 << l;
            continue;
        }
        if (has_inner) {
            obb_of_geom(G, F, l, G->ei, &A);
            obb_of_obstacle(o, o->ei, &B);
            if (!obb_separated(&A, &B, BOX_INNER_MARGIN)) {
                *open &= ~(1 << l);
                *hitm |= 1 << l;
            }
        }
    }
}

static void boxes_self(const Model *m, const Block *b, int ga, int gb, int *open, int *hitm)
{
    const Geom *GA = &m->geom[ga], *GB = &m->geom[gb];
    const double(*FA)[W] = b->F[m->outer[GA->s0].frame];
    const double(*FB)[W] = b->F[m->outer[GB->s0].frame];
    const int has_inner = GA->ei[0] > 0.0 && GB->ei[0] > 0.0;
    Obb A, B;
    for (int l = 0; l < W; l++) {
        if (!((*open >> l) & 1))
            continue;
        obb_of_geom(GA, FA, l, GA->eo, &A);
        obb_of_geom(GB, FB, l, GB->eo, &B);
        Round RA, RB;
        round_of(&A, GA->cap, GA->caph, &RA);
        round_of(&B, GB->cap, GB->caph, &RB);
        if (rounds_apart(&RA, &RB)) {
            *open &= ~(1 << l);
            continue;
        }
        Round SA, SB;
        if (solid_of(&A, GA->ei, GA->cap, GA->caph, &SA) && solid_of(&B, GB->ei, GB->cap, GB->caph, &SB) &&
            solids_share_point(&SA, &SB)) {
            *open &= ~(1 << l);
            *hitm |= 1 << l;
            continue;
        }
        if (has_inner) {
            obb_of_geom(GA, FA, l, GA->ei, &A);
            obb_of_geom(GB, FB, l, GB->ei, &B);
            if (!obb_separated(&A, &B, BOX_INNER_MARGIN)) {
                *open &= ~(1 << l);
                *hitm |= 1 << l;
            }
        }
    }
}

static int block_test(Model *m, Block *b, int nl, int stop_any, int *verdict)
{
    return use_avx2 ? block_test_avx2(m, b, nl, stop_any, verdict) : block_test_scalar(m, b, nl, stop_any, verdict);
}

/* ------------------------------------------------------------------------ block scratch */

static int block_alloc(const Model *m, Block *b)
{
    b->oc = malloc(sizeof(double) * 3 * W * (size_t)(m->S + 1));
    b->ic = malloc(sizeof(double) * 3 * W * (size_t)(m->T + 1));
    b->cc = malloc(sizeof(double) * 3 * W * (size_t)(m->K + 1));
    b->gc = malloc(sizeof(double) * 3 * W * (size_t)(m->G + 1));
    b->link_placed = malloc((size_t)m->K + 1);
    b->inner_placed = malloc((size_t)m->G + 1);
    if (!b->oc || !b->ic || !b->cc || !b->gc || !b->link_placed || !b->inner_placed) {
        free(b->gc);
        free(b->oc);
        free(b->ic);
        free(b->cc);
        free(b->link_placed);
        free(b->inner_placed);
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

static void block_free(Block *b)
{
    free(b->gc);
    free(b->oc);
    free(b->ic);
    free(b->cc);
    free(b->link_placed);
    free(b->inner_placed);
}

#else /* ======================================================================== lane code */

/* Four lanes of doubles: AVX2 registers in the second pass, a plain array in the first; every
 * operation is one IEEE operation per lane in both (no FMA), so the two give the same bits. */
#if SK_LANE_PASS == 2
#define V __m256d
#define V_LOAD(p) _mm256_loadu_pd(p)
#define V_SET(x) _mm256_set1_pd(x)
#define V_ADD(a, b) _mm256_add_pd(a, b)
#define V_SUB(a, b) _mm256_sub_pd(a, b)
#define V_MUL(a, b) _mm256_mul_pd(a, b)
#define V_POS(a) _mm256_max_pd(a, _mm256_setzero_pd())
#define V_ABS(a) _mm256_andnot_pd(_mm256_set1_pd(-0.0), a)
#define V_SQRT(a) _mm256_sqrt_pd(a)
#define V_STORE(p, a) _mm256_storeu_pd(p, a)
#define V_LE(a, b) _mm256_movemask_pd(_mm256_cmp_pd(a, b, _CMP_LE_OQ))
#define V_LT(a, b) _mm256_movemask_pd(_mm256_cmp_pd(a, b, _CMP_LT_OQ))
#else
typedef struct {
    double v[W];
} Lanes;
#define V Lanes
static inline SK_ATTR Lanes SK(v_load)(const double *p)
{
    Lanes r;
    for (int l = 0; l < W; l++)
        r.v[l] = p[l];
    return r;
}
static inline SK_ATTR Lanes SK(v_set)(double x)
{
    Lanes r;
    for (int l = 0; l < W; l++)
        r.v[l] = x;
    return r;
}
#define LANEWISE(name, expr)                                                                                          \
    static inline SK_ATTR Lanes SK(name)(Lanes a, Lanes b)                                                            \
    {                                                                                                                 \
        Lanes r;                                                                                                      \
        for (int l = 0; l < W; l++)                                                                                   \
            r.v[l] = expr;                                                                                            \
        return r;                                                                                                     \
    }
LANEWISE(v_add, a.v[l] + b.v[l])
LANEWISE(v_sub, a.v[l] - b.v[l])
LANEWISE(v_mul, a.v[l] * b.v[l])
#undef LANEWISE
static inline SK_ATTR Lanes SK(v_pos)(Lanes a)
{
    for (int l = 0; l < W; l++)
        a.v[l] = a.v[l] > 0.0 ? a.v[l] : 0.0;
    return a;
}
static inline SK_ATTR Lanes SK(v_abs)(Lanes a)
{
    for (int l = 0; l < W; l++)
        a.v[l] = fabs(a.v[l]);
    return a;
}
static inline SK_ATTR Lanes SK(v_sqrt)(Lanes a)
{
    for (int l = 0; l < W; l++)
        a.v[l] = sqrt(a.v[l]);
    return a;
}
static inline SK_ATTR void SK(v_store)(double *p, Lanes a)
{
    for (int l = 0; l < W; l++)
        p[l] = a.v[l];
}
static inline SK_ATTR int SK(v_le)(Lanes a, Lanes b)
{
    int m = 0;
    for (int l = 0; l < W; l++)
        m |= (a.v[l] <= b.v[l]) << l;
    return m;
}
static inline SK_ATTR int SK(v_lt)(Lanes a, Lanes b)
{
    int m = 0;
    for (int l = 0; l < W; l++)
        m |= (a.v[l] < b.v[l]) << l;
    return m;
}
#define V_LOAD(p) SK(v_load)(p)
#define V_SET(x) SK(v_set)(x)
#define V_ADD(a, b) SK(v_add)(a, b)
#define V_SUB(a, b) SK(v_sub)(a, b)
#define V_MUL(a, b) SK(v_mul)(a, b)
#define V_POS(a) SK(v_pos)(a)
#define V_ABS(a) SK(v_abs)(a)
#define V_SQRT(a) SK(v_sqrt)(a)
#define V_STORE(p, a) SK(v_store)(p, a)
#define V_LE(a, b) SK(v_le)(a, b)
#define V_LT(a, b) SK(v_lt)(a, b)
#endif

/* r0 * x + r1 * y + r2 * z + t, lane by lane, in this order */
#define V_AFFINE(r0, r1, r2, t, x, y, z)                                                                              \
    V_ADD(V_ADD(V_ADD(V_MUL(V_SET(r0), x), V_MUL(V_SET(r1), y)), V_MUL(V_SET(r2), z)), V_SET(t))

/* lanes whose centre (x, y, z: W values each) lies within sqrt(thr2) of the obstacle (outer: <=, inner: <) */
static inline SK_ATTR int SK(near_obstacle)(const Obstacle *o, const double *px, const double *py, const double *pz,
                                            double thr2, int strict)
{
    const V x = V_LOAD(px), y = V_LOAD(py), z = V_LOAD(pz);
    const double *R = o->R;
    const V lx = V_AFFINE(R[0], R[1], R[2], o->p[0], x, y, z);
    const V ly = V_AFFINE(R[3], R[4], R[5], o->p[1], x, y, z);
    const V lz = V_AFFINE(R[6], R[7], R[8], o->p[2], x, y, z);
    V d2;
    if (o->kind == 1) { /* cylinder: radial and axial excess */
        const V ar = V_POS(V_SUB(V_SQRT(V_ADD(V_MUL(lx, lx), V_MUL(ly, ly))), V_SET(o->h[0])));
        const V az = V_POS(V_SUB(V_ABS(lz), V_SET(o->h[2])));
        d2 = V_ADD(V_MUL(ar, ar), V_MUL(az, az));
    } else if (o->kind == 2) { /* sphere */
        const V ar = V_POS(V_SUB(V_SQRT(V_ADD(V_ADD(V_MUL(lx, lx), V_MUL(ly, ly)), V_MUL(lz, lz))), V_SET(o->h[0])));
        d2 = V_MUL(ar, ar);
    } else { /* box */
        const V ax = V_POS(V_SUB(V_ABS(lx), V_SET(o->h[0])));
        const V ay = V_POS(V_SUB(V_ABS(ly), V_SET(o->h[1])));
        const V az = V_POS(V_SUB(V_ABS(lz), V_SET(o->h[2])));
        d2 = V_ADD(V_ADD(V_MUL(ax, ax), V_MUL(ay, ay)), V_MUL(az, az));
    }
    return strict ? V_LT(d2, V_SET(thr2)) : V_LE(d2, V_SET(thr2));
}

/* lanes where two centres (x, y, z rows of W each) lie within sqrt(thr2) of each other */
static inline SK_ATTR int SK(near_pair)(const double *a, const double *b, double thr2, int strict)
{
    const V dx = V_SUB(V_LOAD(a), V_LOAD(b));
    const V dy = V_SUB(V_LOAD(a + W), V_LOAD(b + W));
    const V dz = V_SUB(V_LOAD(a + 2 * W), V_LOAD(b + 2 * W));
    const V d2 = V_ADD(V_ADD(V_MUL(dx, dx), V_MUL(dy, dy)), V_MUL(dz, dz));
    return strict ? V_LT(d2, V_SET(thr2)) : V_LE(d2, V_SET(thr2));
}

/* a sphere's centre placed by its frame in every lane */
static inline SK_ATTR void SK(place)(const Block *b, const Ball *s, double *out)
{
    const double(*F)[W] = b->F[s->frame];
    const V cx = V_SET(s->c[0]), cy = V_SET(s->c[1]), cz = V_SET(s->c[2]);
    for (int r = 0; r < 3; r++) {
        const V v = V_ADD(V_ADD(V_ADD(V_MUL(V_LOAD(F[4 * r]), cx), V_MUL(V_LOAD(F[4 * r + 1]), cy)),
                                V_MUL(V_LOAD(F[4 * r + 2]), cz)),
                          V_LOAD(F[4 * r + 3]));
        V_STORE(out + r * W, v);
    }
}

static inline SK_ATTR void SK(place_link)(const Model *m, Block *b, int k)
{
    if (b->link_placed[k])
        return;
    const Link *L = &m->link[k];
    for (int s = m->geom[L->g0].s0; s < m->geom[L->g1 - 1].s1; s++)
        SK(place)(b, &m->outer[s], b->oc + 3 * W * s);
    b->link_placed[k] = 1;
}

/* The bounds in B, lane by lane, of a box (centre c, half sizes h in the frame F) through |R|, widened. */
static inline SK_ATTR void SK(frame_bounds)(const double (*F)[W], const double *c, const double *h, double (*lo)[W],
                                             double (*hi)[W])
{
    for (int i = 0; i < 3; i++) {
        const V r0 = V_LOAD(F[4 * i]), r1 = V_LOAD(F[4 * i + 1]), r2 = V_LOAD(F[4 * i + 2]);
        const V x = V_ADD(V_ADD(V_ADD(V_MUL(r0, V_SET(c[0])), V_MUL(r1, V_SET(c[1]))), V_MUL(r2, V_SET(c[2]))),
                          V_LOAD(F[4 * i + 3]));
        const V e0 = V_ADD(V_ADD(V_MUL(V_ABS(r0), V_SET(h[0])), V_MUL(V_ABS(r1), V_SET(h[1]))),
                           V_MUL(V_ABS(r2), V_SET(h[2])));
        const V e = V_ADD(V_MUL(e0, V_SET(1.0 + 1e-9)), V_SET(1e-9));
        V_STORE(lo[i], V_SUB(x, e));
        V_STORE(hi[i], V_ADD(x, e));
    }
}

/* Lanes of `mask` where the bounds lo, hi (per lane) meet the obstacle's. */
static inline SK_ATTR int SK(bounds_meet)(const Obstacle *o, const double (*lo)[W], const double (*hi)[W], int mask)
{
    for (int i = 0; i < 3 && mask; i++)
        mask &= V_LE(V_LOAD(lo[i]), V_SET(o->bhi[i])) & V_LE(V_SET(o->blo[i]), V_LOAD(hi[i]));
    return mask;
}

/* Lanes of `mask` where geometry g's outer spheres' box may meet the obstacle (its bounds placed once a block). */
static inline SK_ATTR int SK(geom_meets)(const Model *m, Block *b, int g, const Obstacle *o, int mask)
{
    if (!b->gbox_placed[g]) {
        SK(frame_bounds)(b->F[m->outer[m->geom[g].s0].frame], m->geom[g].sc, m->geom[g].sh, b->glo[g], b->ghi[g]);
        b->gbox_placed[g] = 1;
    }
    return SK(bounds_meet)(o, (const double(*)[W])b->glo[g], (const double(*)[W])b->ghi[g], mask);
}

static inline SK_ATTR void SK(place_inner)(const Model *m, Block *b, int g)
{
    if (b->inner_placed[g])
        return;
    for (int t = m->geom[g].t0; t < m->geom[g].t1; t++)
        SK(place)(b, &m->inner[t], b->ic + 3 * W * t);
    b->inner_placed[g] = 1;
}

/*
 * Sort the block's nl configurations (frames already in b->F) into verdict[0..nl).
 * stop_any: return as soon as one lane is a HIT (an edge). With m->record set (one
 * configuration), the keys of the pairs left to FCL are appended to m->keys.
 * Returns the lanes found HIT as a bit mask, or -1 on an allocation failure.
 */
static SK_ATTR int SK(block_test)(Model *m, Block *b, int nl, int stop_any, int *verdict)
{
    const int all = (1 << nl) - 1;
    int active = all, hit = 0, unsure = 0;
    memset(b->link_placed, 0, (size_t)m->K);
    memset(b->inner_placed, 0, (size_t)m->G);
    memset(b->gbox_placed, 0, (size_t)m->G);
    for (int k = 0; k < m->K; k++)
        SK(place)(b, &m->coarse[k], b->cc + 3 * W * k);
    for (int g = 0; g < m->G; g++)
        SK(place)(b, &m->gball[g], b->gc + 3 * W * g);
    /* the scene: per link, the obstacles the grid finds near its coarse ball in the active lanes (or all) */
    for (int k = 0; k < m->K && active; k++) {
        const Link *L = &m->link[k];
        const double *cc = b->cc + 3 * W * k;
        int nc = m->E;
        const int *cand = m->cand;
        double qlo[3][W], qhi[3][W]; /* per lane: the bounds of the link's outer spheres (grid_on, a moving link) */
        int bounded = 0;
        if (m->grid_on && m->fixed_cand && m->fixed_cand[k]) {
            if (!m->fixed_cut[k]) {
                /* keep the candidates that one of the (unmoving) link's outer spheres is near, through the tests
                 * below (the ball, a geometry's ball, its spheres): those are the same in every configuration,
                 * and an obstacle no outer sphere is near is never looked at past them */
                int n = 0;
                SK(place_link)(m, b, k);
                for (int ci = 0; ci < m->fixed_n[k]; ci++) {
                    const Obstacle *o = &m->obs[m->fixed_cand[k][ci]];
                    int keep = 0;
                    if ((L->gbits & ~o->skip) != 0 && SK(near_obstacle)(o, cc, cc + W, cc + 2 * W, m->coarse[k].r2, 0))
                        for (int g = L->g0; g < L->g1 && !keep; g++) {
                            if ((o->skip >> g) & 1)
                                continue;
                            const double *gc = b->gc + 3 * W * g;
                            if (!SK(near_obstacle)(o, gc, gc + W, gc + 2 * W, m->gball[g].r2, 0))
                                continue;
                            for (int s = m->geom[g].s0; s < m->geom[g].s1 && !keep; s++) {
                                const double *c = b->oc + 3 * W * s;
                                keep = SK(near_obstacle)(o, c, c + W, c + 2 * W, m->outer[s].r2, 0) != 0;
                            }
                        }
                    if (keep)
                        m->fixed_cand[k][n++] = m->fixed_cand[k][ci];
                }
                m->fixed_n[k] = n;
                m->fixed_cut[k] = 1;
            }
            cand = m->fixed_cand[k];
            nc = m->fixed_n[k];
        } else if (m->grid_on) {
            double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
            const double r = m->coarse[k].r;
            /* per lane, the coarse ball's bounds cut to those of the link's box (placed by its frame): both hold
             * every outer sphere, so every obstacle one of them comes near meets them, and the grid finds it */
            if (L->frame >= 0)
                SK(frame_bounds)(b->F[L->frame], L->bc, L->bh, qlo, qhi);
            for (int l = 0; l < W; l++)
                for (int i = 0; i < 3; i++) {
                    const double v = cc[i * W + l];
                    const double a = v - r, z = v + r;
                    qlo[i][l] = L->frame < 0 || a > qlo[i][l] ? a : qlo[i][l];
                    qhi[i][l] = L->frame < 0 || z < qhi[i][l] ? z : qhi[i][l];
                    if ((active >> l) & 1) {
                        lo[i] = qlo[i][l] < lo[i] ? qlo[i][l] : lo[i];
                        hi[i] = qhi[i][l] > hi[i] ? qhi[i][l] : hi[i];
                    }
                }
            bounded = 1;
            nc = grid_query(m, lo, hi);
        }
        for (int ci = 0; ci < nc && active; ci++) {
            const Obstacle *o = &m->obs[m->grid_on ? cand[ci] : ci];
            if ((L->gbits & ~o->skip) == 0)
                continue;
            /* the lanes where the obstacle meets the bounds of the link's spheres (no other lane has one near it) */
            const int lanes = bounded ? SK(bounds_meet)(o, (const double(*)[W])qlo, (const double(*)[W])qhi, active)
                                      : active;
            if (!lanes)
                continue;
            int near = SK(near_obstacle)(o, cc, cc + W, cc + 2 * W, m->coarse[k].r2, 0) & lanes;
            if (!near)
                continue;
            for (int g = L->g0; g < L->g1; g++) {
                if ((o->skip >> g) & 1)
                    continue;
                const Geom *G = &m->geom[g];
                const double *gc = b->gc + 3 * W * g;
                int ng = SK(near_obstacle)(o, gc, gc + W, gc + 2 * W, m->gball[g].r2, 0) & near;
                if (ng) /* and where its box of outer spheres meets it (no other lane has one of them near it) */
                    ng = SK(geom_meets)(m, b, g, o, ng);
                if (!ng)
                    continue;
                SK(place_link)(m, b, k);
                int mg = 0;
                for (int s = G->s0; s < G->s1 && mg != ng; s++) {
                    const double *c = b->oc + 3 * W * s;
                    mg |= SK(near_obstacle)(o, c, c + W, c + 2 * W, m->outer[s].r2, 0) & ng;
                }
                if (!mg)
                    continue;
                int mh = 0;
                if (o->kind != 3 && G->t1 > G->t0) {
                    SK(place_inner)(m, b, g);
                    for (int t = G->t0; t < G->t1 && mh != mg; t++) {
                        const double *c = b->ic + 3 * W * t;
                        mh |= SK(near_obstacle)(o, c, c + W, c + 2 * W, m->inner[t].r2, 1) & mg;
                    }
                }
                int open = mg & ~mh;
                if (open)
                    boxes_env(m, b, g, o, &open, &mh);
                if (!claim_hits) {
                    open |= mh;
                    mh = 0;
                }
                if (mh) {
                    hit |= mh;
                    active &= ~mh;
                    if (stop_any)
                        goto done;
                }
                if (open) {
                    unsure |= open;
                    if (m->record && push_key(m, (int64_t)g * m->n_env + o->index) < 0)
                        return -1;
                }
            }
        }
    }
    /* the self-collision pairs */
    for (int p = 0; p < m->P && active; p++) {
        const int ga = m->pair[p][0], gb = m->pair[p][1];
        const Geom *A = &m->geom[ga], *B = &m->geom[gb];
        const int ka = A->link, kb = B->link;
        const double rr = m->coarse[ka].r + m->coarse[kb].r;
        int near = SK(near_pair)(b->cc + 3 * W * ka, b->cc + 3 * W * kb, rr * rr, 0) & active;
        if (!near)
            continue;
        const double rg = m->gball[ga].r + m->gball[gb].r;
        near &= SK(near_pair)(b->gc + 3 * W * ga, b->gc + 3 * W * gb, rg * rg, 0);
        if (!near)
            continue;
        SK(place_link)(m, b, ka);
        SK(place_link)(m, b, kb);
        int mg = 0;
        const double *gcb = b->gc + 3 * W * gb;
        for (int s = A->s0; s < A->s1 && mg != near; s++) {
            const double rs = m->outer[s].r + m->gball[gb].r;
            const int ns = SK(near_pair)(b->oc + 3 * W * s, gcb, rs * rs, 0) & near;
            if (!ns)
                continue;
            for (int u = B->s0; u < B->s1 && (mg & ns) != ns; u++) {
                const double r = m->outer[s].r + m->outer[u].r;
                mg |= SK(near_pair)(b->oc + 3 * W * s, b->oc + 3 * W * u, r * r, 0) & ns;
            }
        }
        if (!mg)
            continue;
        int mh = 0;
        if (A->t1 > A->t0 && B->t1 > B->t0) {
            SK(place_inner)(m, b, ga);
            SK(place_inner)(m, b, gb);
            for (int s = A->t0; s < A->t1 && mh != mg; s++)
                for (int u = B->t0; u < B->t1 && mh != mg; u++) {
                    const double r = m->inner[s].r + m->inner[u].r;
                    mh |= SK(near_pair)(b->ic + 3 * W * s, b->ic + 3 * W * u, r * r, 1) & mg;
                }
        }
        int open = mg & ~mh;
        if (open)
            boxes_self(m, b, ga, gb, &open, &mh);
        if (!claim_hits) {
            open |= mh;
            mh = 0;
        }
        if (mh) {
            hit |= mh;
            active &= ~mh;
            if (stop_any)
                goto done;
        }
        if (open) {
            unsure |= open;
            if (m->record && push_key(m, -1 - (int64_t)p) < 0)
                return -1;
        }
    }
done:
    for (int l = 0; l < nl; l++)
        verdict[l] = (hit >> l) & 1 ? V_HIT : ((unsure >> l) & 1 ? V_UNSURE : V_FREE);
    return hit;
}

#undef V
#undef V_LOAD
#undef V_SET
#undef V_ADD
#undef V_SUB
#undef V_MUL
#undef V_POS
#undef V_ABS
#undef V_SQRT
#undef V_STORE
#undef V_LE
#undef V_LT
#undef V_AFFINE
#endif /* SK_LANE_PASS */

#ifndef SK_LANE_PASS
/* ------------------------------------------------------------------------ Python glue */

static int read_q(PyObject *o, double *q)
{
    if (PyList_Check(o) || PyTuple_Check(o)) {
        PyObject *fast = PySequence_Fast(o, "q");
        if (!fast)
            return -1;
        if (PySequence_Fast_GET_SIZE(fast) != NJ) {
            Py_DECREF(fast);
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: q must have 6 entries");
            return -1;
        }
        PyObject **it = PySequence_Fast_ITEMS(fast);
        for (int i = 0; i < NJ; i++) {
            q[i] = PyFloat_AsDouble(it[i]);
            if (q[i] == -1.0 && PyErr_Occurred()) {
                Py_DECREF(fast);
                return -1;
            }
        }
        Py_DECREF(fast);
        return 0;
    }
    Py_buffer v;
    if (PyObject_GetBuffer(o, &v, PyBUF_C_CONTIGUOUS) < 0)
        return -1;
    if (v.len != NJ * (Py_ssize_t)sizeof(double) || (v.format && strcmp(v.format, "d") != 0)) {
        PyBuffer_Release(&v);
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: q must be 6 float64 values");
        return -1;
    }
    memcpy(q, v.buf, NJ * sizeof(double));
    PyBuffer_Release(&v);
    return 0;
}

static int get_f64(PyObject *o, Py_buffer *v, Py_ssize_t row, const char *what, int writable)
{
    if (PyObject_GetBuffer(o, v, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (v->itemsize != 8 || (v->format && strcmp(v->format, "d") != 0) || v->len % (row * 8) != 0) {
        PyErr_Format(PyExc_ValueError, "_sphere_kernel: %s must be float64 rows of %zd", what, row);
        PyBuffer_Release(v);
        return -1;
    }
    return 0;
}

static int get_i64(PyObject *o, Py_buffer *v, Py_ssize_t row, const char *what)
{
    if (PyObject_GetBuffer(o, v, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (v->itemsize != 8 || (v->format && strcmp(v->format, "q") != 0 && strcmp(v->format, "l") != 0) ||
        v->len % (row * 8) != 0) {
        PyErr_Format(PyExc_ValueError, "_sphere_kernel: %s must be int64 rows of %zd", what, row);
        PyBuffer_Release(v);
        return -1;
    }
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The grid over the obstacles' bounds in B (each obstacle's box: sum_i e_i |u_i| per axis), made when
 * there are at least GRID_MIN_OBSTACLES. */
static int grid_build(Model *m)
{
    m->grid_on = 0;
    if (m->E < GRID_MIN_OBSTACLES)
        return 0;
    double *box = malloc(sizeof(double) * 6 * (size_t)m->E);
    if (!box) {
        PyErr_NoMemory();
        return -1;
    }
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int e = 0; e < m->E; e++) {
        const Obstacle *o = &m->obs[e];
        for (int r = 0; r < 3; r++) {
            const double h = o->eo[0] * fabs(o->R[r]) + o->eo[1] * fabs(o->R[3 + r]) + o->eo[2] * fabs(o->R[6 + r]);
            box[6 * e + r] = o->c[r] - h * (1.0 + 1e-12) - 1e-9;
            box[6 * e + 3 + r] = o->c[r] + h * (1.0 + 1e-12) + 1e-9;
            lo[r] = box[6 * e + r] < lo[r] ? box[6 * e + r] : lo[r];
            hi[r] = box[6 * e + 3 + r] > hi[r] ? box[6 * e + 3 + r] : hi[r];
        }
    }
    double ext = 0.0;
    for (int r = 0; r < 3; r++)
        ext = hi[r] - lo[r] > ext ? hi[r] - lo[r] : ext;
    /* the cell: twice the median obstacle's largest box edge, within GRID_SMALL_CELL .. GRID_MIN_CELL (small
     * obstacles in big cells make each query test many that are far; small cells make it visit many cells),
     * and no more than GRID_MAX_CELLS per axis */
    double *edge = malloc(sizeof(double) * (size_t)m->E);
    if (!edge) {
        free(box);
        PyErr_NoMemory();
        return -1;
    }
    for (int e = 0; e < m->E; e++) {
        double big = 0.0;
        for (int r = 0; r < 3; r++)
            big = box[6 * e + 3 + r] - box[6 * e + r] > big ? box[6 * e + 3 + r] - box[6 * e + r] : big;
        edge[e] = big;
    }
    qsort(edge, (size_t)m->E, sizeof(double), cmp_double);
    double cell = 2.0 * edge[m->E / 2];
    free(edge);
    cell = cell < grid_small_cell ? grid_small_cell : (cell > GRID_MIN_CELL ? GRID_MIN_CELL : cell);
    m->gcell = ext / GRID_MAX_CELLS > cell ? ext / GRID_MAX_CELLS : cell;
    size_t cells = 1;
    for (int r = 0; r < 3; r++) {
        m->glo[r] = lo[r];
        int n = (int)ceil((hi[r] - lo[r]) / m->gcell);
        m->gn[r] = n < 1 ? 1 : (n > GRID_MAX_CELLS ? GRID_MAX_CELLS : n);
        cells *= (size_t)m->gn[r];
    }
    m->gstart = calloc(cells + 1, sizeof(int));
    m->stamp = calloc((size_t)m->E, sizeof(int));
    m->cand = malloc(sizeof(int) * (size_t)m->E);
    if (!m->gstart || !m->stamp || !m->cand) {
        free(box);
        PyErr_NoMemory();
        return -1;
    }
    for (int pass = 0; pass < 2; pass++) { /* count, then fill */
        for (int e = 0; e < m->E; e++) {
            int a[3], z[3];
            for (int r = 0; r < 3; r++) {
                a[r] = (int)floor((box[6 * e + r] - m->glo[r]) / m->gcell);
                z[r] = (int)floor((box[6 * e + 3 + r] - m->glo[r]) / m->gcell);
                a[r] = a[r] < 0 ? 0 : (a[r] > m->gn[r] - 1 ? m->gn[r] - 1 : a[r]);
                z[r] = z[r] < 0 ? 0 : (z[r] > m->gn[r] - 1 ? m->gn[r] - 1 : z[r]);
            }
            for (int x = a[0]; x <= z[0]; x++)
                for (int y = a[1]; y <= z[1]; y++)
                    for (int w = a[2]; w <= z[2]; w++) {
                        const size_t c = ((size_t)x * (size_t)m->gn[1] + (size_t)y) * (size_t)m->gn[2] + (size_t)w;
                        if (pass == 0)
                            m->gstart[c + 1]++;
                        else
                            m->gitems[m->gstart[c]++] = e;
                    }
        }
        if (pass == 0) {
            for (size_t c = 0; c < cells; c++)
                m->gstart[c + 1] += m->gstart[c];
            m->gitems = malloc(sizeof(int) * (size_t)(m->gstart[cells] + 1));
            if (!m->gitems) {
                free(box);
                PyErr_NoMemory();
                return -1;
            }
        }
    }
    for (size_t c = cells; c > 0; c--) /* the fill moved each start to the next cell's */
        m->gstart[c] = m->gstart[c - 1];
    m->gstart[0] = 0;
    /* each cell's bounds: the union of its obstacles' bounds, cut to the cell (widened by 1e-9 m; the end cells
     * reach out without end): a point of an obstacle that lies in the cell, by the floor of the grid's index, lies
     * inside them, so a box that misses them meets none of the cell's obstacles there */
    m->gbound = malloc(sizeof(float) * 6 * (cells + 1));
    if (!m->gbound) {
        free(box);
        PyErr_NoMemory();
        return -1;
    }
    for (int x = 0; x < m->gn[0]; x++)
        for (int y = 0; y < m->gn[1]; y++)
            for (int w = 0; w < m->gn[2]; w++) {
                const size_t c = ((size_t)x * (size_t)m->gn[1] + (size_t)y) * (size_t)m->gn[2] + (size_t)w;
                const int at[3] = {x, y, w};
                double blo[3] = {INFINITY, INFINITY, INFINITY}, bhi[3] = {-INFINITY, -INFINITY, -INFINITY};
                for (int i = m->gstart[c]; i < m->gstart[c + 1]; i++)
                    for (int r = 0; r < 3; r++) {
                        const int e = m->gitems[i];
                        blo[r] = box[6 * e + r] < blo[r] ? box[6 * e + r] : blo[r];
                        bhi[r] = box[6 * e + 3 + r] > bhi[r] ? box[6 * e + 3 + r] : bhi[r];
                    }
                for (int r = 0; r < 3; r++) {
                    const double c0 = at[r] == 0 ? -INFINITY : m->glo[r] + at[r] * m->gcell - 1e-9;
                    const double c1 = at[r] == m->gn[r] - 1 ? INFINITY : m->glo[r] + (at[r] + 1) * m->gcell + 1e-9;
                    const double a = blo[r] > c0 ? blo[r] : c0, z = bhi[r] < c1 ? bhi[r] : c1;
                    float fa = (float)a, fz = (float)z;
                    if ((double)fa > a)
                        fa = nextafterf(fa, -INFINITY);
                    if ((double)fz < z)
                        fz = nextafterf(fz, INFINITY);
                    m->gbound[6 * c + r] = fa;
                    m->gbound[6 * c + 3 + r] = fz;
                }
            }
    free(box);
    m->stamp_now = 0;
    m->grid_on = 1;
    /* the links that hang from B: their coarse ball's candidates are the same in every configuration */
    m->fixed_cand = calloc((size_t)m->K + 1, sizeof(int *));
    m->fixed_n = calloc((size_t)m->K + 1, sizeof(int));
    m->fixed_cut = calloc((size_t)m->K + 1, 1);
    if (!m->fixed_cand || !m->fixed_n || !m->fixed_cut) {
        PyErr_NoMemory();
        return -1;
    }
    for (int k = 0; k < m->K; k++) {
        const Ball *c = &m->coarse[k];
        if (c->frame != 0)
            continue;
        double lo[3], hi[3];
        for (int i = 0; i < 3; i++) { /* the lane code's bounds of the placed centre (B: the identity frame) */
            lo[i] = c->c[i] - c->r;
            hi[i] = c->c[i] + c->r;
        }
        const int n = grid_query(m, lo, hi);
        m->fixed_cand[k] = malloc(sizeof(int) * (size_t)(n + 1));
        if (!m->fixed_cand[k]) {
            PyErr_NoMemory();
            return -1;
        }
        memcpy(m->fixed_cand[k], m->cand, sizeof(int) * (size_t)n);
        m->fixed_n[k] = n;
    }
    return 0;
}

static void model_dealloc(Model *m)
{
    if (m->fixed_cand)
        for (int k = 0; k < m->K; k++)
            free(m->fixed_cand[k]);
    free(m->fixed_cand);
    free(m->fixed_n);
    free(m->fixed_cut);
    free(m->gstart);
    free(m->gbound);
    free(m->gitems);
    free(m->stamp);
    free(m->cand);
    free(m->outer);
    free(m->inner);
    free(m->coarse);
    free(m->gball);
    free(m->geom);
    free(m->link);
    free(m->obs);
    free(m->pair);
    free(m->keys);
    free(m->unsure);
    if (m->scratch) {
        block_free(m->scratch);
        free(m->scratch);
    }
    Py_TYPE(m)->tp_free((PyObject *)m);
}

static void fill_balls(Ball *out, const double *rows, Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *r = rows + 5 * i;
        out[i].frame = (int)r[0];
        out[i].c[0] = r[1];
        out[i].c[1] = r[2];
        out[i].c[2] = r[3];
        out[i].r = r[4];
        out[i].r2 = r[4] * r[4];
    }
}

/*
 * Model(fk, outer, inner, coarse, geoms, obstacles, obstacle_ids, pairs, n_env, rho, geometry_boxes, obstacle_boxes)
 *   fk (108,) the packed D-H parameters (DHParameters._fk_pack)
 *   outer (S, 5), inner (T, 5), coarse (K, 5): frame, centre in that frame (3), radius
 *   geoms (G, 5) int64: link, first and end outer sphere, first and end inner sphere (links contiguous)
 *   obstacles (E, 16): kind, R (9, row-major: point in the obstacle = R c + p), p (3), half sizes (3)
 *   obstacle_ids (E, 2) int64: index in the caller's environment, mask of geometries not checked
 *   pairs (P, 2) int64: the self-collision geometry pairs
 *   n_env: the caller's environment count (pair keys are geometry * n_env + index)
 *   rho (6,): bound (m/rad) on how fast any point of the arm moves per rad of each joint
 *   geometry_boxes (G, 20): box rotation (9) and centre (3) in the frame the geometry hangs from, half
 *       sizes of a box containing it (3) and of one inside it (3, zeros: none), capsule radius and
 *       half length (2, zeros: none)
 *   obstacle_boxes (E, 8): the same half sizes and capsule, in the obstacle's frame
 */
static PyObject *model_new(PyTypeObject *type, PyObject *args, PyObject *kw)
{
    (void)kw;
    PyObject *o[8];
    int n_env;
    PyObject *orho, *ogb, *oeb;
    if (!PyArg_ParseTuple(args, "OOOOOOOOiOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &n_env, &orho,
                          &ogb, &oeb))
        return NULL;
    Py_buffer b[11];
    int got = 0;
    Model *m = NULL;
    static const Py_ssize_t rows[8] = {FK_PACK_LEN, 5, 5, 5, 5, 16, 2, 2};
    static const char *names[8] = {"fk", "outer", "inner", "coarse", "geoms", "obstacles", "obstacle_ids", "pairs"};
    for (; got < 8; got++) {
        const int is_int = got == 4 || got == 6 || got == 7;
        if ((is_int ? get_i64(o[got], &b[got], rows[got], names[got])
                    : get_f64(o[got], &b[got], rows[got], names[got], 0)) < 0)
            goto fail;
    }
    if (get_f64(orho, &b[8], NJ, "rho", 0) < 0)
        goto fail;
    got = 9;
    if (get_f64(ogb, &b[9], 20, "geometry boxes", 0) < 0)
        goto fail;
    got = 10;
    if (get_f64(oeb, &b[10], 8, "obstacle boxes", 0) < 0)
        goto fail;
    got = 11;
    if (b[0].len != FK_PACK_LEN * 8 || b[8].len != NJ * 8) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: fk must have 108 and rho 6 values");
        goto fail;
    }
    m = (Model *)type->tp_alloc(type, 0);
    if (!m)
        goto fail;
    memcpy(m->fk, b[0].buf, sizeof(m->fk));
    memcpy(m->rho, b[8].buf, sizeof(m->rho));
    m->S = (int)(b[1].len / 40);
    m->T = (int)(b[2].len / 40);
    m->K = (int)(b[3].len / 40);
    m->G = (int)(b[4].len / 40);
    m->E = (int)(b[5].len / 128);
    m->P = (int)(b[7].len / 16);
    m->n_env = n_env;
    if (m->G > MAX_GEOMS || b[6].len / 16 != m->E || b[9].len / (20 * 8) != m->G || b[10].len / 64 != m->E) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: at most 63 geometries, one id row per obstacle");
        goto fail;
    }
    m->outer = calloc((size_t)m->S + 1, sizeof(Ball));
    m->inner = calloc((size_t)m->T + 1, sizeof(Ball));
    m->coarse = calloc((size_t)m->K + 1, sizeof(Ball));
    m->geom = calloc((size_t)m->G + 1, sizeof(Geom));
    m->gball = calloc((size_t)m->G + 1, sizeof(Ball));
    m->link = calloc((size_t)m->K + 1, sizeof(Link));
    m->obs = calloc((size_t)m->E + 1, sizeof(Obstacle));
    m->pair = calloc((size_t)m->P + 1, sizeof(int[2]));
    if (!m->outer || !m->inner || !m->coarse || !m->gball || !m->geom || !m->link || !m->obs || !m->pair) {
        PyErr_NoMemory();
        goto fail;
    }
    fill_balls(m->outer, b[1].buf, m->S);
    fill_balls(m->inner, b[2].buf, m->T);
    fill_balls(m->coarse, b[3].buf, m->K);
    const int64_t *gi = b[4].buf;
    for (int k = 0; k < m->K; k++)
        m->link[k].g0 = -1;
    for (int g = 0; g < m->G; g++) {
        Geom *G = &m->geom[g];
        G->link = (int)gi[5 * g];
        G->s0 = (int)gi[5 * g + 1];
        G->s1 = (int)gi[5 * g + 2];
        G->t0 = (int)gi[5 * g + 3];
        G->t1 = (int)gi[5 * g + 4];
        const double *gbx = (const double *)b[9].buf + 20 * g;
        G->cap = gbx[18];
        G->caph = gbx[19];
        memcpy(G->R, gbx, 9 * sizeof(double));
        memcpy(G->t, gbx + 9, 3 * sizeof(double));
        memcpy(G->eo, gbx + 12, 3 * sizeof(double));
        memcpy(G->ei, gbx + 15, 3 * sizeof(double));
        if (G->link < 0 || G->link >= m->K || G->s0 < 0 || G->s1 > m->S || G->s0 >= G->s1 || G->t0 < 0 ||
            G->t1 > m->T || G->t0 > G->t1 || (g > 0 && G->link < m->geom[g - 1].link) ||
            (g > 0 && G->s0 != m->geom[g - 1].s1)) {
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: malformed geometry table");
            goto fail;
        }
        Link *L = &m->link[G->link];
        if (L->g0 < 0)
            L->g0 = g;
        L->g1 = g + 1;
        L->gbits |= (uint64_t)1 << g;
    }
    for (int g = 0; g < m->G; g++) { /* a ball around the geometry's outer spheres (all in one frame) */
        const Geom *G = &m->geom[g];
        double lo[3], hi[3];
        for (int i = 0; i < 3; i++) {
            lo[i] = INFINITY;
            hi[i] = -INFINITY;
        }
        for (int s = G->s0; s < G->s1; s++)
            for (int i = 0; i < 3; i++) {
                const double a = m->outer[s].c[i] - m->outer[s].r, z = m->outer[s].c[i] + m->outer[s].r;
                lo[i] = a < lo[i] ? a : lo[i];
                hi[i] = z > hi[i] ? z : hi[i];
            }
        Ball *gb = &m->gball[g];
        gb->frame = m->outer[G->s0].frame;
        for (int i = 0; i < 3; i++) {
            m->geom[g].sc[i] = 0.5 * (lo[i] + hi[i]);
            m->geom[g].sh[i] = (0.5 * (hi[i] - lo[i])) * (1.0 + 1e-9) + 1e-9;
        }
        double r = 0.0;
        for (int i = 0; i < 3; i++)
            gb->c[i] = 0.5 * (lo[i] + hi[i]);
        for (int s = G->s0; s < G->s1; s++) {
            const double dx = m->outer[s].c[0] - gb->c[0], dy = m->outer[s].c[1] - gb->c[1],
                         dz = m->outer[s].c[2] - gb->c[2];
            const double e = sqrt(dx * dx + dy * dy + dz * dz) + m->outer[s].r;
            r = e > r ? e : r;
            if (m->outer[s].frame != gb->frame) {
                PyErr_SetString(PyExc_ValueError, "_sphere_kernel: a geometry's spheres hang from different frames");
                goto fail;
            }
        }
        gb->r = r * (1.0 + 1e-12) + 1e-12;
        gb->r2 = gb->r * gb->r;
    }
    for (int k = 0; k < m->K; k++)
        if (m->link[k].g0 < 0) {
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: a link without geometry");
            goto fail;
        }
    for (int k = 0; k < m->K; k++) { /* the box of the link's outer spheres in their frame (the grid's query) */
        Link *L = &m->link[k];
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        L->frame = m->outer[m->geom[L->g0].s0].frame;
        for (int s = m->geom[L->g0].s0; s < m->geom[L->g1 - 1].s1; s++) {
            if (m->outer[s].frame != L->frame)
                L->frame = -1;
            for (int i = 0; i < 3; i++) {
                const double a = m->outer[s].c[i] - m->outer[s].r, z = m->outer[s].c[i] + m->outer[s].r;
                lo[i] = a < lo[i] ? a : lo[i];
                hi[i] = z > hi[i] ? z : hi[i];
            }
        }
        for (int i = 0; i < 3; i++) {
            L->bc[i] = 0.5 * (lo[i] + hi[i]);
            L->bh[i] = (0.5 * (hi[i] - lo[i])) * (1.0 + 1e-9) + 1e-9;
        }
    }
    for (int i = 0; i < m->S + m->T + m->K; i++) {
        const Ball *s = i < m->S ? &m->outer[i] : (i < m->S + m->T ? &m->inner[i - m->S] : &m->coarse[i - m->S - m->T]);
        if (s->frame < 0 || s->frame >= NF) {
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: sphere frame out of range");
            goto fail;
        }
    }
    const double *od = b[5].buf;
    const int64_t *oi = b[6].buf;
    for (int e = 0; e < m->E; e++) {
        Obstacle *ob = &m->obs[e];
        const double *r = od + 16 * e;
        ob->kind = (int)r[0];
        memcpy(ob->R, r + 1, 9 * sizeof(double));
        memcpy(ob->p, r + 10, 3 * sizeof(double));
        memcpy(ob->h, r + 13, 3 * sizeof(double));
        ob->index = oi[2 * e];
        const double *ebx = (const double *)b[10].buf + 8 * e;
        ob->cap = ebx[6];
        ob->caph = ebx[7];
        memcpy(ob->eo, ebx, 3 * sizeof(double));
        memcpy(ob->ei, ebx + 3, 3 * sizeof(double));
        for (int r = 0; r < 3; r++) /* origin = -R^T p */
            ob->c[r] = -(ob->R[r] * ob->p[0] + ob->R[3 + r] * ob->p[1] + ob->R[6 + r] * ob->p[2]);
        for (int r = 0; r < 3; r++) { /* the bounds in B of its containing box, as the grid's */
            const double h = ob->eo[0] * fabs(ob->R[r]) + ob->eo[1] * fabs(ob->R[3 + r]) + ob->eo[2] * fabs(ob->R[6 + r]);
            ob->blo[r] = ob->c[r] - h * (1.0 + 1e-12) - 1e-9;
            ob->bhi[r] = ob->c[r] + h * (1.0 + 1e-12) + 1e-9;
        }
        ob->skip = (uint64_t)oi[2 * e + 1];
        if (ob->kind < 0 || ob->kind > 3) {
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: unknown obstacle kind");
            goto fail;
        }
    }
    if (grid_build(m) < 0)
        goto fail;
    const int64_t *pi = b[7].buf;
    for (int p = 0; p < m->P; p++) {
        m->pair[p][0] = (int)pi[2 * p];
        m->pair[p][1] = (int)pi[2 * p + 1];
        if (m->pair[p][0] < 0 || m->pair[p][0] >= m->G || m->pair[p][1] < 0 || m->pair[p][1] >= m->G) {
            PyErr_SetString(PyExc_ValueError, "_sphere_kernel: self pair out of range");
            goto fail;
        }
    }
    m->scratch = malloc(sizeof(Block));
    if (!m->scratch) {
        PyErr_NoMemory();
        goto fail;
    }
    if (block_alloc(m, m->scratch) < 0) {
        free(m->scratch);
        m->scratch = NULL;
        goto fail;
    }
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&b[i]);
    return (PyObject *)m;
fail:
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&b[i]);
    Py_XDECREF(m);
    return NULL;
}

/* check(q, record[, count]) -> 0 free, 1 collision, 2 ask FCL (pairs() then names the pairs if record), -1 not
 * finite; count = False: not counted in checked() (a second look at a configuration already counted) */
static PyObject *model_check(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 && nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "check(q, record[, count])");
        return NULL;
    }
    double q[1][NJ];
    if (read_q(args[0], q[0]) < 0)
        return NULL;
    if (!finite6(q[0]))
        return PyLong_FromLong(-1);
    m->record = PyObject_IsTrue(args[1]);
    m->n_keys = 0;
    Block *bp = m->scratch;
    block_frames(m, bp, (const double(*)[NJ])q, 1);
    if (nargs < 3 || PyObject_IsTrue(args[2]))
        m->checked += 1;
    int v[W];
    int r = block_test(m, bp, 1, 0, v);
    m->record = 0;
    if (r < 0)
        return PyErr_NoMemory();
    return PyLong_FromLong(v[0]);
}

/* batch(Q (n, 6), out int8 (n,), stop_at_first) -> 0, or -1 if Q is not finite.
 * out: 0 free, 1 collision, 2 ask FCL, 3 not checked (after the first collision with stop_at_first) */
static PyObject *model_batch(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "batch(Q, out, stop_at_first)");
        return NULL;
    }
    Py_buffer bq, bo;
    if (get_f64(args[0], &bq, NJ, "Q", 0) < 0)
        return NULL;
    if (PyObject_GetBuffer(args[1], &bo, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&bq);
        return NULL;
    }
    const Py_ssize_t n = bq.len / (NJ * 8);
    PyObject *res = NULL;
    const int stop = PyObject_IsTrue(args[2]);
    const double(*Q)[NJ] = (const double(*)[NJ])bq.buf;
    int8_t *out = bo.buf;
    Block *bp = m->scratch;
    if (bo.len != n) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: out must have one byte per configuration");
        goto done;
    }
    for (Py_ssize_t i = 0; i < n; i++)
        if (!finite6(Q[i])) {
            res = PyLong_FromLong(-1);
            goto done;
        }
    m->record = 0;
    Py_ssize_t i = 0;
    for (; i < n; i += W) {
        const int nl = n - i < W ? (int)(n - i) : W;
        int v[W];
        block_frames(m, bp, Q + i, nl);
        m->checked += nl;
        const int h = block_test(m, bp, nl, 0, v);
        for (int l = 0; l < nl; l++)
            out[i + l] = (int8_t)v[l];
        if (stop && h) {
            i += W;
            break;
        }
    }
    for (; i < n; i++)
        out[i] = V_SKIPPED;
    res = PyLong_FromLong(0);
done:
    PyBuffer_Release(&bo);
    PyBuffer_Release(&bq);
    return res;
}

/* For each joint j, a bound on the distance from joint j's axis of any point of the spheres it moves
 * (those on frames >= j), over the straight segment qa -> qb: the distance from the axis point o_j is
 * known at both ends, and along the way it changes only through the joints after j, at most by
 * sum_{i>j} |dq_i| rho_i over the whole segment, so it stays below (d(qa) + d(qb) + that) / 2. */
static void edge_arm_lengths(const Model *m, const double *qa, const double *qb, double *D)
{
    double Fa[NJ * 12], Fb[NJ * 12];
    fk_frames6(m->fk, qa, Fa);
    fk_frames6(m->fk, qb, Fb);
    double after[NJ + 1];
    after[NJ] = 0.0;
    for (int j = NJ - 1; j >= 0; j--)
        after[j] = after[j + 1] + fabs(qb[j] - qa[j]) * m->rho[j];
    for (int j = 0; j < NJ; j++)
        D[j] = 0.0;
    for (int s = 0; s < m->S; s++) {
        const Ball *b = &m->outer[s];
        if (b->frame == 0)
            continue;
        const double *A = Fa + 12 * (b->frame - 1), *B = Fb + 12 * (b->frame - 1);
        double ca[3], cb[3];
        for (int r = 0; r < 3; r++) {
            ca[r] = A[4 * r] * b->c[0] + A[4 * r + 1] * b->c[1] + A[4 * r + 2] * b->c[2] + A[4 * r + 3];
            cb[r] = B[4 * r] * b->c[0] + B[4 * r + 1] * b->c[1] + B[4 * r + 2] * b->c[2] + B[4 * r + 3];
        }
        for (int j = 0; j < b->frame; j++) { /* joint j + 1 moves frames j + 1 .. 6 */
            const double *Oa = Fa + 12 * j, *Ob = Fb + 12 * j;
            const double da = sqrt((ca[0] - Oa[3]) * (ca[0] - Oa[3]) + (ca[1] - Oa[7]) * (ca[1] - Oa[7]) +
                                   (ca[2] - Oa[11]) * (ca[2] - Oa[11]));
            const double db = sqrt((cb[0] - Ob[3]) * (cb[0] - Ob[3]) + (cb[1] - Ob[7]) * (cb[1] - Ob[7]) +
                                   (cb[2] - Ob[11]) * (cb[2] - Ob[11]));
            const double e = 0.5 * (da + db + after[j + 1]) + b->r;
            D[j] = e > D[j] ? e : D[j];
        }
    }
}

/* number of states of the edge qa -> qb and whether the start is one of them */
static Py_ssize_t edge_count(const Model *m, const double *qa, const double *qb, int dense, double step, double cstep,
                             int *with_start)
{
    double mx = 0.0;
    for (int i = 0; i < NJ; i++) {
        const double d = fabs(qb[i] - qa[i]);
        mx = d > mx ? d : mx;
    }
    double n = ceil(mx / step);
    if (dense) {
        double D[NJ], len = 0.0;
        edge_arm_lengths(m, qa, qb, D);
        for (int i = 0; i < NJ; i++)
            len += fabs(qb[i] - qa[i]) * D[i];
        const double nc = ceil(len / cstep);
        n = nc > n ? nc : n;
    }
    *with_start = dense;
    if (!(n >= 1.0))
        n = 1.0;
    if (n > 1e8)
        n = 1e8;
    return (Py_ssize_t)n;
}

static int edge_args(PyObject *const *args, Py_ssize_t nargs, double *qa, double *qb, int *dense, double *step,
                     double *cstep)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "edge(qa, qb, dense, step, cartesian_step)");
        return -1;
    }
    if (read_q(args[0], qa) < 0 || read_q(args[1], qb) < 0)
        return -1;
    *dense = PyObject_IsTrue(args[2]);
    *step = PyFloat_AsDouble(args[3]);
    *cstep = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred())
        return -1;
    if (!(*step > 0.0) || !(*cstep > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: steps must be positive");
        return -1;
    }
    return 0;
}

/* edge_states(qa, qb, dense, step, cartesian_step) -> (n, with_start): states k / n, k = (0 or 1) .. n */
static PyObject *model_edge_states(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    double qa[NJ], qb[NJ], step, cstep;
    int dense, with_start;
    if (edge_args(args, nargs, qa, qb, &dense, &step, &cstep) < 0)
        return NULL;
    if (!finite6(qa) || !finite6(qb))
        return Py_BuildValue("(ni)", (Py_ssize_t)-1, 0);
    const Py_ssize_t n = edge_count(m, qa, qb, dense, step, cstep, &with_start);
    return Py_BuildValue("(ni)", n, with_start);
}

/* edge(qa, qb, dense, step, cartesian_step) -> 0 free, 1 collision, 2 ask FCL about unsure(), -1 not finite */
static PyObject *model_edge(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    double qa[NJ], qb[NJ], step, cstep;
    int dense, with_start;
    if (edge_args(args, nargs, qa, qb, &dense, &step, &cstep) < 0)
        return NULL;
    m->n_unsure = 0;
    if (!finite6(qa) || !finite6(qb))
        return PyLong_FromLong(-1);
    const Py_ssize_t n = edge_count(m, qa, qb, dense, step, cstep, &with_start);
    double dq[NJ];
    for (int i = 0; i < NJ; i++)
        dq[i] = qb[i] - qa[i];
    Block *bp = m->scratch;
    m->record = 0;
    /* visiting order: the end, the start (dense), then the multiples of step / 2^k not yet seen */
    Py_ssize_t top = 1;
    while (top < n)
        top <<= 1;
    Py_ssize_t level = top, j = 0;
    int phase = 0; /* 0: end, 1: start, 2: levels */
    int result = V_FREE;
    for (;;) {
        double q[W][NJ];
        int nl = 0;
        while (nl < W) {
            Py_ssize_t k;
            if (phase == 0) {
                k = n;
                phase = with_start ? 1 : 2;
            } else if (phase == 1) {
                k = 0;
                phase = 2;
            } else {
                if (j == 0)
                    j = level;
                else
                    j += 2 * level;
                if (j >= n) { /* n itself came first */
                    if (level == 1)
                        break;
                    level >>= 1;
                    j = 0;
                    continue;
                }
                k = j;
            }
            const double t = (double)k / (double)n;
            for (int i = 0; i < NJ; i++)
                q[nl][i] = qa[i] + dq[i] * t;
            nl++;
        }
        if (nl == 0)
            break;
        int v[W];
        block_frames(m, bp, (const double(*)[NJ])q, nl);
        m->checked += nl;
        const int h = block_test(m, bp, nl, 1, v);
        if (h < 0) {
            return PyErr_NoMemory();
        }
        if (h) {
            result = V_HIT;
            break;
        }
        for (int l = 0; l < nl; l++)
            if (v[l] == V_UNSURE) {
                if (push_unsure(m, q[l]) < 0) {
                    return PyErr_NoMemory();
                }
                result = V_UNSURE;
            }
        if (nl < W)
            break;
    }
    if (result == V_HIT)
        m->n_unsure = 0;
    return PyLong_FromLong(result);
}

/* apart(q, a, b, self) -> True if the shapes of geometry a and of the caller's environment object b (self
 * False) or geometry b (self True) are certainly apart at q, by the exact support-function test (an object
 * out of reach is apart); False means "ask FCL". Skip masks and the ACM are not consulted: for allowed
 * touches. */
static PyObject *model_apart(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "apart(q, a, b, self)");
        return NULL;
    }
    double q[1][NJ];
    if (read_q(args[0], q[0]) < 0)
        return NULL;
    const long a = PyLong_AsLong(args[1]), bidx = PyLong_AsLong(args[2]);
    const int is_self = PyObject_IsTrue(args[3]);
    if (PyErr_Occurred() || is_self < 0)
        return NULL;
    if (!finite6(q[0])) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: q is not finite");
        return NULL;
    }
    if (a < 0 || a >= m->G || (is_self && (bidx < 0 || bidx >= m->G))) {
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: geometry out of range");
        return NULL;
    }
    const Obstacle *o = NULL;
    if (!is_self) {
        for (int e = 0; e < m->E; e++)
            if (m->obs[e].index == bidx)
                o = &m->obs[e];
        if (!o)
            Py_RETURN_TRUE; /* out of the arm's reach */
    }
    Block *bp = m->scratch;
    block_frames(m, bp, (const double(*)[NJ])q, 1);
    const Geom *GA = &m->geom[a];
    Obb A, B;
    Round RA, RB;
    obb_of_geom(GA, bp->F[m->outer[GA->s0].frame], 0, GA->eo, &A);
    round_of(&A, GA->cap, GA->caph, &RA);
    if (is_self) {
        const Geom *GB = &m->geom[bidx];
        obb_of_geom(GB, bp->F[m->outer[GB->s0].frame], 0, GB->eo, &B);
        round_of(&B, GB->cap, GB->caph, &RB);
    } else {
        obb_of_obstacle(o, o->eo, &B);
        round_of(&B, o->cap, o->caph, &RB);
    }
    return PyBool_FromLong(rounds_apart(&RA, &RB));
}

static PyObject *model_pairs(Model *m, PyObject *noarg)
{
    (void)noarg;
    PyObject *out = PyList_New(m->n_keys);
    if (!out)
        return NULL;
    for (Py_ssize_t i = 0; i < m->n_keys; i++) {
        PyObject *v = PyLong_FromLongLong(m->keys[i]);
        if (!v) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i, v);
    }
    return out;
}

static PyObject *model_unsure(Model *m, PyObject *noarg)
{
    (void)noarg;
    PyObject *out = PyList_New(m->n_unsure);
    if (!out)
        return NULL;
    for (Py_ssize_t i = 0; i < m->n_unsure; i++) {
        const double *q = m->unsure + NJ * i;
        PyObject *t = Py_BuildValue("(dddddd)", q[0], q[1], q[2], q[3], q[4], q[5]);
        if (!t) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i, t);
    }
    return out;
}

/* frames(q, out (6, 12)): the D-H frames 1..6 (rows 0..2) the kernel places its spheres with */
static PyObject *model_frames(Model *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "frames(q, out)");
        return NULL;
    }
    double q[NJ];
    if (read_q(args[0], q) < 0)
        return NULL;
    Py_buffer bo;
    if (get_f64(args[1], &bo, 12, "out", 1) < 0)
        return NULL;
    if (bo.len != NJ * 12 * 8) {
        PyBuffer_Release(&bo);
        PyErr_SetString(PyExc_ValueError, "_sphere_kernel: out must hold 6 x 12 float64");
        return NULL;
    }
    fk_frames6(m->fk, q, bo.buf);
    PyBuffer_Release(&bo);
    Py_RETURN_NONE;
}

static PyObject *model_counts(Model *m, PyObject *noarg)
{
    (void)noarg;
    return Py_BuildValue("{s:i,s:i,s:i,s:i,s:i,s:i}", "outer", m->S, "inner", m->T, "links", m->K, "geometries", m->G,
                         "obstacles", m->E, "self_pairs", m->P);
}

static PyObject *model_checked(Model *m, PyObject *noarg)
{
    (void)noarg;
    return PyLong_FromLongLong(m->checked);
}

static PyMethodDef model_methods[] = {
    {"checked", (PyCFunction)model_checked, METH_NOARGS, "Configurations this model has looked at."},
    {"check", (PyCFunction)(void (*)(void))model_check, METH_FASTCALL,
     "check(q, record[, count]) -> 0 free, 1 collision, 2 ask FCL, -1 not finite."},
    {"batch", (PyCFunction)(void (*)(void))model_batch, METH_FASTCALL,
     "batch(Q, out, stop_at_first) -> 0, or -1 if Q is not finite; out[i] = 0 / 1 / 2 / 3 (not checked)."},
    {"edge", (PyCFunction)(void (*)(void))model_edge, METH_FASTCALL,
     "edge(qa, qb, dense, step, cartesian_step) -> 0 free, 1 collision, 2 ask FCL about unsure(), -1 not finite."},
    {"edge_states", (PyCFunction)(void (*)(void))model_edge_states, METH_FASTCALL,
     "edge_states(qa, qb, dense, step, cartesian_step) -> (n, with_start)."},
    {"apart", (PyCFunction)(void (*)(void))model_apart, METH_FASTCALL,
     "apart(q, a, b, self) -> True if geometry a and environment object b (or geometry b) are certainly apart."},
    {"pairs", (PyCFunction)model_pairs, METH_NOARGS, "Keys of the pairs the last check(q, True) left to FCL."},
    {"unsure", (PyCFunction)model_unsure, METH_NOARGS, "States of the last edge() the spheres left to FCL."},
    {"frames", (PyCFunction)(void (*)(void))model_frames, METH_FASTCALL, "frames(q, out): D-H frames 1..6."},
    {"counts", (PyCFunction)model_counts, METH_NOARGS, "Sizes of the packed model."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "kejia_arm.planning.collision._sphere_kernel.Model",
    .tp_basicsize = sizeof(Model),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The arm's spheres and the scene's obstacles, packed (see kernel_pack.py).",
    .tp_new = model_new,
    .tp_dealloc = (destructor)model_dealloc,
    .tp_methods = model_methods,
};

static int cpu_has_avx2(void)
{
#ifdef SK_X86
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
    return 0;
#endif
}

/* set_small_cell(m) -> the smallest broad-phase cell (m) of the models made from now on, for measurement: within
 * [0.01, GRID_MIN_CELL]; returns the one before */
static PyObject *py_set_small_cell(PyObject *self, PyObject *arg)
{
    (void)self;
    const double v = PyFloat_AsDouble(arg);
    if (v == -1.0 && PyErr_Occurred())
        return NULL;
    if (!(v >= 0.01 && v <= GRID_MIN_CELL)) {
        PyErr_SetString(PyExc_ValueError, "set_small_cell: the cell must lie in [0.01, 0.15] m");
        return NULL;
    }
    const double was = grid_small_cell;
    grid_small_cell = v;
    return PyFloat_FromDouble(was);
}

/* set_avx2(flag) -> whether the AVX2 lane code is now in use (never where the CPU lacks it) */
static PyObject *py_set_avx2(PyObject *self, PyObject *arg)
{
    (void)self;
    const int want = PyObject_IsTrue(arg);
    if (want < 0)
        return NULL;
    use_avx2 = want && cpu_has_avx2();
    return PyBool_FromLong(use_avx2);
}

static PyObject *py_avx2(PyObject *self, PyObject *noarg)
{
    (void)self;
    (void)noarg;
    return PyBool_FromLong(use_avx2);
}

/* set_claims(flag) -> flag: whether the kernel may call a configuration colliding without FCL */
static PyObject *py_set_claims(PyObject *self, PyObject *arg)
{
    (void)self;
    const int want = PyObject_IsTrue(arg);
    if (want < 0)
        return NULL;
    claim_hits = want;
    return PyBool_FromLong(claim_hits);
}

static PyMethodDef module_methods[] = {
    {"set_claims", py_set_claims, METH_O,
     "set_claims(flag) -> flag. False: FCL confirms every collision too (the kernel only clears)."},
    {"set_avx2", py_set_avx2, METH_O, "set_avx2(flag) -> True if the AVX2 lane code is in use."},
    {"set_small_cell", py_set_small_cell, METH_O, "set_small_cell(m) -> the smallest broad-phase cell before (m)."},
    {"avx2", py_avx2, METH_NOARGS, "True if the AVX2 lane code is in use."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_sphere_kernel", "Compiled sphere filter of the arm's collision model.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__sphere_kernel(void)
{
    if (PyType_Ready(&ModelType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    Py_INCREF(&ModelType);
    if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0) {
        Py_DECREF(&ModelType);
        Py_DECREF(m);
        return NULL;
    }
    use_avx2 = cpu_has_avx2();
    return m;
}
#endif /* !SK_LANE_PASS */

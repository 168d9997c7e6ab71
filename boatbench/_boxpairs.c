/* Fast path of the per-frame box overlaps (boatbench.scoring.engine.pairs.FramePairs): for every
 * frame, every (gt, prediction) pair of its boxes, the pairs with IoU > 0, in the order the numpy
 * path gives them (time step, then gt row, then prediction row).
 *
 * The arithmetic is that of the numpy path operation for operation on the same float64 numbers,
 * so the IoU values are bit-identical (and bit-identical to TrackEval's):
 *   w = min(gx1, px1) - max(gx0, px0); kept only if w > 0, then the same for h;
 *   inter = w * h; union = (area_g + area_p) - inter;
 *   a pair with union <= eps or a box area <= eps has IoU 0 (dropped); else IoU = inter / union.
 * Corners and areas come from the caller. Built with -ffp-contract=off: no fused multiply-add.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <float.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    char *buf;
    Py_ssize_t len, cap;           /* in bytes */
} growable;

static int grow(growable *g, Py_ssize_t need) {
    if (g->len + need <= g->cap) return 1;
    Py_ssize_t cap = g->cap ? g->cap : 4096;
    while (cap < g->len + need) {
        if (cap > PY_SSIZE_T_MAX / 2) return 0;
        cap *= 2;
    }
    char *p = realloc(g->buf, (size_t)cap);
    if (!p) return 0;
    g->buf = p;
    g->cap = cap;
    return 1;
}

/* a read-only C-contiguous 1-d buffer of 8-byte items: 'd' for doubles, or an int64 ('l' / 'q') */
static int get_column(PyObject *obj, Py_buffer *view, int want_double, const char *what) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return 0;
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    int ok = view->ndim == 1 && view->itemsize == 8 && f[1] == '\0' &&
             (want_double ? f[0] == 'd' : (f[0] == 'l' || f[0] == 'q'));
    if (!ok) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s: a contiguous 1-d %s array is required", what,
                     want_double ? "float64" : "int64");
        return 0;
    }
    return 1;
}

enum { FRAMES, GS, NG, PS, NP, GX0, GY0, GX1, GY1, GAREA, PX0, PY0, PX1, PY1, PAREA, NCOLS };
static const char *NAMES[NCOLS] = {"frames", "gs", "ng", "ps", "np", "gx0", "gy0", "gx1", "gy1", "garea",
                                   "px0", "py0", "px1", "py1", "parea"};

PyDoc_STRVAR(overlaps_doc,
"overlaps(frames, gs, ng, ps, np, gx0, gy0, gx1, gy1, garea, px0, py0, px1, py1, parea)\n"
"-> (f, gr, pr, sim): the pairs with IoU > 0 of the given frames (int64, increasing).\n"
"Frame t's gt boxes are rows gs[t] .. gs[t] + ng[t] - 1 of the gt columns (corners x0, y0, x1, y1\n"
"and area, float64), its predictions rows ps[t] .. ps[t] + np[t] - 1 of the prediction columns.\n"
"Returns four bytearrays: time step and gt / prediction row (int64) and IoU (float64) per pair.");

static PyObject *overlaps(PyObject *self, PyObject *args) {
    (void)self;
    if (PyTuple_GET_SIZE(args) != NCOLS) {
        PyErr_Format(PyExc_TypeError, "overlaps takes %d arrays", NCOLS);
        return NULL;
    }
    Py_buffer views[NCOLS];
    int got = 0;
    PyObject *result = NULL;
    growable out[4] = {{0}};
    for (; got < NCOLS; got++)
        if (!get_column(PyTuple_GET_ITEM(args, got), &views[got], got >= GX0, NAMES[got])) goto done;
    const int64_t *frames = views[FRAMES].buf, *gs = views[GS].buf, *ng = views[NG].buf;
    const int64_t *ps = views[PS].buf, *np_ = views[NP].buf;
    const double *gx0 = views[GX0].buf, *gy0 = views[GY0].buf, *gx1 = views[GX1].buf, *gy1 = views[GY1].buf;
    const double *px0 = views[PX0].buf, *py0 = views[PY0].buf, *px1 = views[PX1].buf, *py1 = views[PY1].buf;
    const double *garea = views[GAREA].buf, *parea = views[PAREA].buf;
    Py_ssize_t nframes = views[FRAMES].shape[0], nsteps = views[GS].shape[0];
    Py_ssize_t nbox_g = views[GX0].shape[0], nbox_p = views[PX0].shape[0];
    if (views[NG].shape[0] != nsteps || views[PS].shape[0] != nsteps || views[NP].shape[0] != nsteps) {
        PyErr_SetString(PyExc_ValueError, "gs, ng, ps and np must have one entry per time step");
        goto done;
    }
    for (int k = GY0; k <= GAREA; k++)
        if (views[k].shape[0] != nbox_g) {
            PyErr_SetString(PyExc_ValueError, "the gt columns differ in length");
            goto done;
        }
    for (int k = PY0; k <= PAREA; k++)
        if (views[k].shape[0] != nbox_p) {
            PyErr_SetString(PyExc_ValueError, "the prediction columns differ in length");
            goto done;
        }
    const double eps = DBL_EPSILON;
    for (Py_ssize_t n = 0; n < nframes; n++) {
        int64_t t = frames[n];
        if (t < 0 || t >= nsteps || ng[t] < 0 || np_[t] < 0 || gs[t] < 0 || ps[t] < 0 ||
            gs[t] > nbox_g - ng[t] || ps[t] > nbox_p - np_[t]) {
            PyErr_SetString(PyExc_ValueError, "a frame's rows lie outside the box columns");
            goto done;
        }
        for (int64_t i = gs[t], ie = gs[t] + ng[t]; i < ie; i++) {
            for (int64_t j = ps[t], je = ps[t] + np_[t]; j < je; j++) {
                double w = (gx1[i] < px1[j] ? gx1[i] : px1[j]) - (gx0[i] > px0[j] ? gx0[i] : px0[j]);
                if (!(w > 0)) continue;
                double h = (gy1[i] < py1[j] ? gy1[i] : py1[j]) - (gy0[i] > py0[j] ? gy0[i] : py0[j]);
                if (!(h > 0)) continue;
                double inter = w * h;
                double a1 = garea[i], a2 = parea[j];
                double uni = a1 + a2 - inter;
                if (uni <= eps || a1 <= eps || a2 <= eps) continue;
                double sim = inter / uni;
                if (!(sim > 0)) continue;
                if (!grow(&out[0], 8) || !grow(&out[1], 8) || !grow(&out[2], 8) || !grow(&out[3], 8)) {
                    PyErr_NoMemory();
                    goto done;
                }
                int64_t vals[3] = {t, i, j};
                for (int k = 0; k < 3; k++) {
                    memcpy(out[k].buf + out[k].len, &vals[k], 8);
                    out[k].len += 8;
                }
                memcpy(out[3].buf + out[3].len, &sim, 8);
                out[3].len += 8;
            }
        }
    }
    PyObject *cols[4] = {NULL, NULL, NULL, NULL};
    int ok = 1;
    for (int k = 0; k < 4 && ok; k++)
        ok = (cols[k] = PyByteArray_FromStringAndSize(out[k].buf ? out[k].buf : "", out[k].len)) != NULL;
    if (ok) result = PyTuple_Pack(4, cols[0], cols[1], cols[2], cols[3]);
    for (int k = 0; k < 4; k++) Py_XDECREF(cols[k]);
done:
    for (int k = 0; k < got; k++) PyBuffer_Release(&views[k]);
    for (int k = 0; k < 4; k++) free(out[k].buf);
    return result;
}

static PyMethodDef methods[] = {
    {"overlaps", overlaps, METH_VARARGS, overlaps_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_boxpairs",
                                    "Overlapping box pairs of every frame (a fast path; see overlaps).", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__boxpairs(void) { return PyModule_Create(&module); }

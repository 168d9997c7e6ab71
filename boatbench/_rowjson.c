/* Fast path of the submission reader: a JSON document whose one array of flat rows is decoded
 * straight into column buffers, without a Python object per row or per number.
 *
 * It takes only the plainest form exactly and declines (returns None) on anything else: an
 * unknown or duplicate key, a missing required key, null / true / false, a string with an escape,
 * a control or non-ASCII byte, an integral float or a fraction where an integer belongs, an
 * integer beyond int64 or equal to INT64_MIN, a number whose magnitude is not a normal finite
 * double, a byte-order mark, nesting of the rows, anything after the document. The caller then
 * reads the file the general way, which accepts or reports it.
 *
 * Numbers are correctly rounded (round to nearest, ties to even): exact 128-bit integer
 * arithmetic for up to 19 significant digits and decimal exponents within +-19 (the usual case),
 * CPython's own correctly rounded, locale-independent PyOS_string_to_double otherwise.
 * No recursion: the envelope's other values are skipped with a depth counter (limit 1024) and
 * returned as byte spans for the caller's JSON parser, which checks them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

typedef unsigned __int128 u128;

enum { K_INT = 0, K_REAL = 1, K_STR = 2, K_BOX4 = 3 };
#define MAX_KEYS 16
#define MAX_DEPTH 1024
#define MAX_NUMBER_CHARS 1000

typedef struct {
    const unsigned char *p, *end;
} cursor;

static inline void skip_ws(cursor *c) {
    while (c->p < c->end && (*c->p == ' ' || *c->p == '\n' || *c->p == '\r' || *c->p == '\t'))
        c->p++;
}

static inline int is_digit(unsigned char ch) { return ch >= '0' && ch <= '9'; }

static const uint64_t POW10[20] = {
    1ULL, 10ULL, 100ULL, 1000ULL, 10000ULL, 100000ULL, 1000000ULL, 10000000ULL, 100000000ULL,
    1000000000ULL, 10000000000ULL, 100000000000ULL, 1000000000000ULL, 10000000000000ULL,
    100000000000000ULL, 1000000000000000ULL, 10000000000000000ULL, 100000000000000000ULL,
    1000000000000000000ULL, 10000000000000000000ULL};

static const double POW10D[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                  1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

static inline int bitlen128(u128 x) {
    uint64_t hi = (uint64_t)(x >> 64), lo = (uint64_t)x;
    if (hi) return 128 - __builtin_clzll(hi);
    if (lo) return 64 - __builtin_clzll(lo);
    return 0;
}

/* q * 2**e2 rounded to 53 bits (ties to even; `sticky`: the true value is a little above q). */
static double round_to_double(u128 q, int sticky, int e2) {
    int b = bitlen128(q);
    if (b <= 53) return ldexp((double)(uint64_t)q, e2);     /* exact (sticky is 0 here) */
    int sh = b - 53;
    uint64_t m = (uint64_t)(q >> sh);
    u128 rem = q & ((((u128)1) << sh) - 1);
    u128 half = ((u128)1) << (sh - 1);
    if (rem > half || (rem == half && (sticky || (m & 1)))) {
        m++;
        if (m == (1ULL << 53)) {
            m >>= 1;
            sh++;
        }
    }
    return ldexp((double)m, e2 + sh);
}

/* The correctly rounded double of w * 10**q (w < 2**64, w > 0); 0 where this exact arithmetic does
 * not cover it (the caller then uses the general routine). */
static int exact_decimal(uint64_t w, int q, double *out) {
    if (w < (1ULL << 53) && q >= -22 && q <= 22) {      /* both exact: one correctly rounded operation */
        *out = q >= 0 ? (double)w * POW10D[q] : (double)w / POW10D[-q];
        return 1;
    }
    if (q >= 0 && q <= 19) {
        *out = round_to_double((u128)w * POW10[q], 0, 0);
        return 1;
    }
    if (q < 0 && q >= -19) {
        uint64_t d = POW10[-q];
        int bw = 64 - __builtin_clzll(w), bd = 64 - __builtin_clzll(d);
        int s = 56 + bd - bw;                            /* quotient of at least 55 bits */
        if (s < 0) s = 0;
        u128 n = ((u128)w) << s;                         /* bw + s <= 120 bits */
        u128 quo = n / d, rem = n % d;
        *out = round_to_double(quo, rem != 0, -s);
        return 1;
    }
    return 0;
}

/* Scan one JSON number at c->p (strict RFC 8259 grammar). *is_int: no fraction and no exponent.
 * Returns 0 (decline) on bad grammar. On success *ival (for integers within int64) or *dval. */
typedef struct {
    int is_int;
    int int_ok;       /* integer within [INT64_MIN + 1, INT64_MAX] */
    int64_t ival;
    double dval;      /* set for every number: its correctly rounded double (finite, normal or 0) */
} number;

static int scan_number(cursor *c, number *num) {
    const unsigned char *start = c->p, *p = c->p, *end = c->end;
    int neg = 0;
    if (p < end && *p == '-') {
        neg = 1;
        p++;
    }
    if (p >= end || !is_digit(*p)) return 0;
    uint64_t w = 0;
    int sig = 0;              /* significant digits in w (leading zeros not counted) */
    int dropped = 0;          /* more than 19 significant digits */
    int exp10 = 0;            /* decimal exponent of w's last digit */
    int int_digits = 0;
    if (*p == '0') {
        p++;
        int_digits = 1;
        if (p < end && is_digit(*p)) return 0;   /* leading zero */
    } else {
        while (p < end && is_digit(*p)) {
            if (sig < 19) {
                w = w * 10 + (uint64_t)(*p - '0');
                sig++;
            } else {
                dropped = 1;
                exp10++;
            }
            int_digits++;
            p++;
        }
    }
    num->is_int = 1;
    if (p < end && *p == '.') {
        num->is_int = 0;
        p++;
        if (p >= end || !is_digit(*p)) return 0;
        while (p < end && is_digit(*p)) {
            if (sig < 19) {
                if (w || *p != '0') {
                    w = w * 10 + (uint64_t)(*p - '0');
                    sig += w ? 1 : 0;
                }
                exp10--;
            } else {
                dropped = 1;
            }
            p++;
        }
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
        num->is_int = 0;
        p++;
        int eneg = 0;
        if (p < end && (*p == '+' || *p == '-')) {
            eneg = *p == '-';
            p++;
        }
        if (p >= end || !is_digit(*p)) return 0;
        int e = 0;
        while (p < end && is_digit(*p)) {
            if (e < 100000) e = e * 10 + (*p - '0');
            p++;
        }
        exp10 += eneg ? -e : e;
    }
    c->p = p;
    num->int_ok = 0;
    if (num->is_int && !dropped && int_digits <= 19) {
        /* w holds every digit; within int64 except INT64_MIN (the typed marker of an absent one) */
        if (!neg && w <= (uint64_t)INT64_MAX) {
            num->int_ok = 1;
            num->ival = (int64_t)w;
        } else if (neg && w <= (uint64_t)INT64_MAX) {
            num->int_ok = 1;
            num->ival = -(int64_t)w;
        }
    }
    double v;
    if (w == 0 && !dropped) {
        v = 0.0;
        /* "-0" as an integer is the integer 0; "-0.0" is the float -0.0 */
        if (neg && !num->is_int) v = -0.0;
    } else if (num->is_int && num->int_ok) {
        v = (double)num->ival;                           /* as a JSON integer converted to float */
        if (num->ival == 0 && neg) v = 0.0;
        num->dval = v;
        return 1;
    } else if (!dropped && exact_decimal(w, exp10, &v)) {
        if (neg) v = -v;
    } else {
        size_t len = (size_t)(p - start);
        char buf[MAX_NUMBER_CHARS + 1];
        if (len > MAX_NUMBER_CHARS) return 0;
        memcpy(buf, start, len);
        buf[len] = 0;
        char *stop = NULL;
        v = PyOS_string_to_double(buf, &stop, NULL);
        if (v == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            return 0;
        }
        if (stop != buf + len) return 0;
        if (v == 0.0) return 0;                         /* a non-zero decimal that underflows */
    }
    if (!isfinite(v) || (v != 0.0 && fabs(v) < 2.2250738585072014e-308)) return 0;
    num->dval = v;
    return 1;
}

/* A string without escapes, control or non-ASCII bytes: [*s, *s + *n). Declines otherwise. */
static int scan_plain_string(cursor *c, const unsigned char **s, Py_ssize_t *n) {
    const unsigned char *p = c->p, *end = c->end;
    if (p >= end || *p != '"') return 0;
    p++;
    const unsigned char *b = p;
    while (p < end) {
        unsigned char ch = *p;
        if (ch == '"') {
            *s = b;
            *n = p - b;
            c->p = p + 1;
            return 1;
        }
        if (ch == '\\' || ch < 0x20 || ch >= 0x80) return 0;
        p++;
    }
    return 0;
}

/* Skip one JSON value (any nesting up to MAX_DEPTH, iteratively); the caller's JSON parser checks
 * the span. Returns 0 on an unterminated or too deep value. */
static int skip_value(cursor *c) {
    const unsigned char *p = c->p, *end = c->end;
    int depth = 0;
    if (p >= end) return 0;
    do {
        if (p >= end) return 0;
        unsigned char ch = *p;
        if (ch == '"') {
            p++;
            while (p < end && *p != '"') {
                if (*p == '\\' && ++p >= end) return 0;
                p++;
            }
            if (p >= end) return 0;
            p++;
        } else if (ch == '[' || ch == '{') {
            if (++depth > MAX_DEPTH) return 0;
            p++;
        } else if (ch == ']' || ch == '}') {
            if (--depth < 0) return 0;
            p++;
        } else if (depth == 0) {
            /* a scalar at the top: up to the next delimiter */
            while (p < end && *p != ',' && *p != '}' && *p != ']' && *p != ' ' && *p != '\n' && *p != '\r' &&
                   *p != '\t')
                p++;
            break;
        } else {
            p++;
        }
    } while (depth > 0);
    c->p = p;
    return 1;
}

typedef struct {
    const char *name;
    Py_ssize_t len;
    int kind;
    int required;
    /* output */
    char *buf;              /* K_INT / K_REAL / K_BOX4: the numbers */
    size_t cap;             /* in bytes */
    PyObject *list;         /* K_STR */
    PyObject *last;         /* K_STR: the previous row's string, reused when equal */
    Py_ssize_t present;
} column;

static size_t width_of(int kind) { return kind == K_BOX4 ? 32 : 8; }

static int grow(column *col, Py_ssize_t rows) {
    size_t need = (size_t)rows * width_of(col->kind);
    if (need <= col->cap) return 1;
    size_t cap = col->cap ? col->cap : 4096;
    while (cap < need) cap *= 2;
    char *nb = PyMem_Realloc(col->buf, cap);
    if (!nb) return 0;
    col->buf = nb;
    col->cap = cap;
    return 1;
}

/* Parse the rows array at c->p into the columns. 1: done; 0: declined; -1: a Python error. */
static int parse_rows(cursor *c, column *cols, int ncols, PyObject *absent, Py_ssize_t *nrows) {
    Py_ssize_t n = 0;
    int order[MAX_KEYS], first = 0;      /* the key that followed key k in the last row, the first key */
    for (int k = 0; k < MAX_KEYS; k++) order[k] = k + 1;
    if (c->p >= c->end || *c->p != '[') return 0;
    c->p++;
    skip_ws(c);
    if (c->p < c->end && *c->p == ']') {
        c->p++;
        *nrows = 0;
        return 1;
    }
    for (;;) {
        /* one row */
        for (int k = 0; k < ncols; k++) {
            if (cols[k].kind != K_STR && !grow(&cols[k], n + 1)) {
                PyErr_NoMemory();
                return -1;
            }
        }
        skip_ws(c);
        if (c->p >= c->end || *c->p != '{') return 0;
        c->p++;
        uint32_t seen = 0;
        int expect = first, prev = -1;
        skip_ws(c);
        if (c->p < c->end && *c->p == '}') {
            c->p++;
        } else {
            for (;;) {
                const unsigned char *ks;
                Py_ssize_t kn;
                skip_ws(c);
                if (!scan_plain_string(c, &ks, &kn)) return 0;
                int k = expect;              /* rows usually repeat the previous row's key order */
                if (!(k < ncols && cols[k].len == kn && memcmp(cols[k].name, ks, (size_t)kn) == 0))
                    for (k = 0; k < ncols; k++)
                        if (cols[k].len == kn && memcmp(cols[k].name, ks, (size_t)kn) == 0) break;
                if (k == ncols || (seen & (1u << k))) return 0;    /* unknown or duplicate key */
                seen |= 1u << k;
                if (prev < 0) first = k; else order[prev] = k;
                prev = k;
                expect = order[k];
                skip_ws(c);
                if (c->p >= c->end || *c->p != ':') return 0;
                c->p++;
                skip_ws(c);
                column *col = &cols[k];
                number num;
                if (col->kind == K_INT) {
                    if (!scan_number(c, &num) || !num.is_int || !num.int_ok) return 0;
                    ((int64_t *)col->buf)[n] = num.ival;
                } else if (col->kind == K_REAL) {
                    if (!scan_number(c, &num)) return 0;
                    ((double *)col->buf)[n] = num.dval;
                } else if (col->kind == K_BOX4) {
                    double *box = (double *)col->buf + 4 * n;
                    if (c->p >= c->end || *c->p != '[') return 0;
                    c->p++;
                    for (int j = 0; j < 4; j++) {
                        skip_ws(c);
                        if (!scan_number(c, &num)) return 0;
                        box[j] = num.dval;
                        skip_ws(c);
                        if (c->p >= c->end || *c->p != (j < 3 ? ',' : ']')) return 0;
                        c->p++;
                    }
                } else {
                    const unsigned char *s;
                    Py_ssize_t sn;
                    if (!scan_plain_string(c, &s, &sn)) return 0;
                    PyObject *str;
                    if (col->last && PyUnicode_GET_LENGTH(col->last) == sn &&
                        memcmp(PyUnicode_DATA(col->last), s, (size_t)sn) == 0) {
                        str = col->last;
                        Py_INCREF(str);
                    } else {
                        str = PyUnicode_FromStringAndSize((const char *)s, sn);     /* ASCII */
                        if (!str) return -1;
                        Py_XDECREF(col->last);
                        col->last = str;
                        Py_INCREF(str);
                    }
                    /* rows without the key got `absent` appended below; this row is index n */
                    if (PyList_Append(col->list, str) < 0) {
                        Py_DECREF(str);
                        return -1;
                    }
                    Py_DECREF(str);
                }
                col->present++;
                skip_ws(c);
                if (c->p >= c->end) return 0;
                if (*c->p == ',') {
                    c->p++;
                    continue;
                }
                if (*c->p == '}') {
                    c->p++;
                    break;
                }
                return 0;
            }
        }
        for (int k = 0; k < ncols; k++) {
            if (seen & (1u << k)) continue;
            if (cols[k].required) return 0;
            switch (cols[k].kind) {
            case K_INT: ((int64_t *)cols[k].buf)[n] = INT64_MIN; break;
            case K_REAL: ((double *)cols[k].buf)[n] = NAN; break;
            case K_STR:
                if (PyList_Append(cols[k].list, absent) < 0) return -1;
                break;
            default: return 0;                 /* an optional box: not taken */
            }
        }
        n++;
        skip_ws(c);
        if (c->p >= c->end) return 0;
        if (*c->p == ',') {
            c->p++;
            continue;
        }
        if (*c->p == ']') {
            c->p++;
            break;
        }
        return 0;
    }
    *nrows = n;
    return 1;
}

static void free_columns(column *cols, int ncols) {
    for (int k = 0; k < ncols; k++) {
        PyMem_Free(cols[k].buf);
        Py_XDECREF(cols[k].list);
        Py_XDECREF(cols[k].last);
    }
}

PyDoc_STRVAR(decode_doc,
"decode(data, array_key, keys, other_keys, absent) -> None | (spans, n, columns, present)\n\n"
"data: a JSON document (bytes); array_key: the key of its array of rows; keys: ((name, kind,\n"
"required), ...) of the rows, kind 0 int (int64, absent INT64_MIN), 1 number (float64, absent\n"
"NaN), 2 string (list, absent `absent`), 3 box of 4 numbers (float64 x 4, required only);\n"
"other_keys: the other top-level keys allowed. Returns None where it declines; else spans\n"
"{key: (start, end)} of the other keys' raw values, the row count, {name: bytearray | list} and\n"
"{name: rows with the key}.");

static PyObject *decode(PyObject *self, PyObject *args) {
    Py_buffer view;
    const char *array_key;
    Py_ssize_t array_key_len;
    PyObject *keys, *other_keys, *absent;
    if (!PyArg_ParseTuple(args, "y*s#O!O!O", &view, &array_key, &array_key_len, &PyTuple_Type, &keys, &PyTuple_Type,
                          &other_keys, &absent))
        return NULL;
    PyObject *result = NULL, *spans = NULL, *out_cols = NULL, *out_present = NULL;
    column cols[MAX_KEYS];
    int ncols = (int)PyTuple_GET_SIZE(keys);
    memset(cols, 0, sizeof cols);
    if (ncols > MAX_KEYS) {
        PyErr_SetString(PyExc_ValueError, "too many keys");
        goto done;
    }
    for (int k = 0; k < ncols; k++) {
        PyObject *item = PyTuple_GET_ITEM(keys, k);
        PyObject *name;
        int kind, required;
        if (!PyArg_ParseTuple(item, "Uip", &name, &kind, &required)) goto done;
        cols[k].name = PyUnicode_AsUTF8AndSize(name, &cols[k].len);
        if (!cols[k].name) goto done;
        if (kind < K_INT || kind > K_BOX4) {
            PyErr_SetString(PyExc_ValueError, "unknown kind");
            goto done;
        }
        cols[k].kind = kind;
        cols[k].required = required;
        if (kind == K_STR && !(cols[k].list = PyList_New(0))) goto done;
    }
    Py_ssize_t nother = PyTuple_GET_SIZE(other_keys);
    if (nother > 32) {
        PyErr_SetString(PyExc_ValueError, "too many keys");
        goto done;
    }
    if (!(spans = PyDict_New())) goto done;

    cursor c = {(const unsigned char *)view.buf, (const unsigned char *)view.buf + view.len};
    Py_ssize_t nrows = -1;
    uint64_t seen_other = 0;
    int st;
    skip_ws(&c);
    if (c.p >= c.end || *c.p != '{') goto decline;
    c.p++;
    skip_ws(&c);
    if (c.p < c.end && *c.p == '}') goto decline;         /* no rows */
    for (;;) {
        const unsigned char *ks;
        Py_ssize_t kn;
        skip_ws(&c);
        if (!scan_plain_string(&c, &ks, &kn)) goto decline;
        skip_ws(&c);
        if (c.p >= c.end || *c.p != ':') goto decline;
        c.p++;
        skip_ws(&c);
        if (kn == array_key_len && memcmp(ks, array_key, (size_t)kn) == 0) {
            if (nrows >= 0) goto decline;                  /* duplicate */
            st = parse_rows(&c, cols, ncols, absent, &nrows);
            if (st < 0) goto done;
            if (st == 0) goto decline;
        } else {
            Py_ssize_t j = 0;
            for (; j < nother; j++) {
                PyObject *o = PyTuple_GET_ITEM(other_keys, j);
                Py_ssize_t on;
                const char *os = PyUnicode_Check(o) ? PyUnicode_AsUTF8AndSize(o, &on) : NULL;
                if (!os) goto done_type;
                if (on == kn && memcmp(os, ks, (size_t)kn) == 0) break;
            }
            if (j == nother || (seen_other & (1ULL << j))) goto decline;
            seen_other |= 1ULL << j;
            const unsigned char *vs = c.p;
            if (!skip_value(&c)) goto decline;
            PyObject *span = Py_BuildValue("(nn)", (Py_ssize_t)(vs - (const unsigned char *)view.buf),
                                           (Py_ssize_t)(c.p - (const unsigned char *)view.buf));
            if (!span || PyDict_SetItem(spans, PyTuple_GET_ITEM(other_keys, j), span) < 0) {
                Py_XDECREF(span);
                goto done;
            }
            Py_DECREF(span);
        }
        skip_ws(&c);
        if (c.p >= c.end) goto decline;
        if (*c.p == ',') {
            c.p++;
            continue;
        }
        if (*c.p == '}') {
            c.p++;
            break;
        }
        goto decline;
    }
    skip_ws(&c);
    if (c.p != c.end || nrows < 0) goto decline;

    if (!(out_cols = PyDict_New()) || !(out_present = PyDict_New())) goto done;
    for (int k = 0; k < ncols; k++) {
        PyObject *name = PyTuple_GET_ITEM(PyTuple_GET_ITEM(keys, k), 0), *val, *cnt;
        if (cols[k].present == 0) continue;                  /* no row has it */
        if (cols[k].kind == K_STR) {
            val = cols[k].list;
            Py_INCREF(val);
        } else {
            val = PyByteArray_FromStringAndSize(cols[k].buf, (Py_ssize_t)(nrows * width_of(cols[k].kind)));
            if (!val) goto done;
        }
        if (PyDict_SetItem(out_cols, name, val) < 0) {
            Py_DECREF(val);
            goto done;
        }
        Py_DECREF(val);
        if (!(cnt = PyLong_FromSsize_t(cols[k].present))) goto done;
        if (PyDict_SetItem(out_present, name, cnt) < 0) {
            Py_DECREF(cnt);
            goto done;
        }
        Py_DECREF(cnt);
    }
    result = Py_BuildValue("(OnOO)", spans, nrows, out_cols, out_present);
    goto done;
done_type:
    PyErr_SetString(PyExc_TypeError, "other_keys must be strings");
    goto done;
decline:
    result = Py_None;
    Py_INCREF(result);
done:
    free_columns(cols, ncols);
    Py_XDECREF(spans);
    Py_XDECREF(out_cols);
    Py_XDECREF(out_present);
    PyBuffer_Release(&view);
    return result;
}

PyDoc_STRVAR(parse_number_doc,
"parse_number(text) -> float | int | None: one JSON number as the row decoder reads it (an int for\n"
"an integer within int64 other than INT64_MIN); None where it declines.");

static PyObject *parse_number(PyObject *self, PyObject *arg) {
    Py_buffer view;
    if (PyObject_GetBuffer(arg, &view, PyBUF_SIMPLE) < 0) return NULL;
    cursor c = {(const unsigned char *)view.buf, (const unsigned char *)view.buf + view.len};
    number num;
    int ok = scan_number(&c, &num) && c.p == c.end;
    PyBuffer_Release(&view);
    if (!ok) Py_RETURN_NONE;
    if (num.is_int && num.int_ok) return PyLong_FromLongLong(num.ival);
    return PyFloat_FromDouble(num.dval);
}

static PyMethodDef methods[] = {
    {"decode", decode, METH_VARARGS, decode_doc},
    {"parse_number", parse_number, METH_O, parse_number_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rowjson",
                                    "Column-writing decoder of flat JSON rows (a fast path; see decode).", -1,
                                    methods};

PyMODINIT_FUNC PyInit__rowjson(void) { return PyModule_Create(&module); }

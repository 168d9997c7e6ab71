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

enum { K_INT = 0, K_REAL = 1, K_STR = 2, K_BOX4 = 3, K_NULLABLE_REAL = 4, K_BOOL = 6, K_BOOL01 = 7, K_RAW = 8 };
#define LIST_KIND(kind) ((kind) == K_STR)
#define BOOL_ABSENT 2
/* K_NULLABLE_REAL: a number or null; null is written as this NaN, an absent value as the usual NaN */
#define NULL_NAN_BITS 0x7ff8000000000001ULL
#define MAX_ARRAYS 4
#define MAX_KEYS 32
#define MAX_DEPTH 1024
#define MAX_NUMBER_CHARS 1000

typedef struct {
    const unsigned char *p, *end, *start;
} cursor;

static inline void skip_ws(cursor *c) {
    while (c->p < c->end && (*c->p == ' ' || *c->p == '\n' || *c->p == '\r' || *c->p == '\t'))
        c->p++;
}

static inline int is_digit(unsigned char ch) { return ch >= '0' && ch <= '9'; }

static inline int same_bytes(const char *a, const unsigned char *b, Py_ssize_t n) {
    for (Py_ssize_t i = 0; i < n; i++)
        if ((unsigned char)a[i] != b[i]) return 0;
    return 1;
}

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
    uint64_t w = 0;                                   /* every digit, valid while there are at most 19 */
    const unsigned char *ip = p;                      /* the integer digits [ip, ie) */
    while (p < end && is_digit(*p)) w = w * 10 + (uint64_t)(*p++ - '0');
    const unsigned char *ie = p, *fp = p, *fe = p;    /* the fraction digits [fp, fe) */
    if (ie == ip || (*ip == '0' && ie - ip > 1)) return 0;     /* no digit, or a leading zero */
    num->is_int = 1;
    if (p < end && *p == '.') {
        num->is_int = 0;
        fp = ++p;
        while (p < end && is_digit(*p)) w = w * 10 + (uint64_t)(*p++ - '0');
        fe = p;
        if (fe == fp) return 0;
    }
    int exp10 = 0;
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
        exp10 = eneg ? -e : e;
    }
    c->p = p;
    num->int_ok = 0;
    if (p - start > MAX_NUMBER_CHARS) return 0;       /* not taken (and no int overflow below) */
    int exact = (ie - ip) + (fe - fp) <= 19;          /* every digit fits w (leading zeros included) */
    if (exact) {
        exp10 -= (int)(fe - fp);
    } else {
        /* more digits: the first 19 significant ones, or the general routine below */
        int sig = 0;
        w = 0;
        const unsigned char *q = ip;
        for (; q < ie; q++) {
            if (sig == 0 && *q == '0') continue;
            if (sig == 19) break;
            w = w * 10 + (uint64_t)(*q - '0');
            sig++;
        }
        if (q < ie) {
            exact = 0;                                 /* integer digits beyond 19 */
        } else {
            const unsigned char *r = fp;
            for (; r < fe; r++) {
                if (sig == 0 && *r == '0') {
                    exp10--;
                    continue;
                }
                if (sig == 19) break;
                w = w * 10 + (uint64_t)(*r - '0');
                sig++;
                exp10--;
            }
            exact = r == fe;
        }
    }
    if (num->is_int && exact) {
        /* within int64 except INT64_MIN (the typed marker of an absent one) */
        if (w <= (uint64_t)INT64_MAX) {
            num->int_ok = 1;
            num->ival = neg ? -(int64_t)w : (int64_t)w;
            num->dval = (double)num->ival;             /* a JSON integer converted to float; "-0" is 0 */
            return 1;
        }
    }
    double v;
    if (exact && w == 0) {
        v = neg && !num->is_int ? -0.0 : 0.0;          /* "-0" as an integer is 0; "-0.0" is -0.0 */
    } else if (exact && exact_decimal(w, exp10, &v)) {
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
        if (v == 0.0) return 0;                         /* zero digits beyond 19, or an underflow: not taken */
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

static size_t width_of(int kind) {
    return kind == K_BOX4 ? 32 : kind == K_RAW ? 16 : (kind == K_BOOL || kind == K_BOOL01) ? 1 : 8;
}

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

/* Row i lacks the key: the column's absent marker; 0 for a box (not taken where absent). */
static int fill_absent(column *col, Py_ssize_t i) {
    switch (col->kind) {
    case K_INT: ((int64_t *)col->buf)[i] = INT64_MIN; return 1;
    case K_REAL:
    case K_NULLABLE_REAL: ((double *)col->buf)[i] = NAN; return 1;
    case K_BOOL:
    case K_BOOL01: ((unsigned char *)col->buf)[i] = BOOL_ABSENT; return 1;
    case K_RAW: ((int64_t *)col->buf)[2 * i] = ((int64_t *)col->buf)[2 * i + 1] = -1; return 1;
    default: return 0;
    }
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
    uint32_t all = ncols >= 32 ? 0xffffffffu : ((1u << ncols) - 1), required = 0;
    uint32_t strs = 0;
    for (int k = 0; k < ncols; k++) {
        if (cols[k].required) required |= 1u << k;
        if (LIST_KIND(cols[k].kind)) strs |= 1u << k;
    }
    /* a number column gets its buffer at the first row that has the key (earlier rows: absent),
       so that keys no row carries cost nothing */
    uint32_t allocated = 0;
    Py_ssize_t cap_rows = 0;
    for (;;) {
        /* one row */
        if (n >= cap_rows) {
            cap_rows = cap_rows ? 2 * cap_rows : 1024;
            for (int k = 0; k < ncols; k++) {
                if (((allocated >> k) & 1) && !grow(&cols[k], cap_rows)) {
                    PyErr_NoMemory();
                    return -1;
                }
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
                if (!(k < ncols && cols[k].len == kn && same_bytes(cols[k].name, ks, kn)))
                    for (k = 0; k < ncols; k++)
                        if (cols[k].len == kn && same_bytes(cols[k].name, ks, kn)) break;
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
                if (!LIST_KIND(col->kind) && !((allocated >> k) & 1)) {
                    if (!grow(col, cap_rows)) {
                        PyErr_NoMemory();
                        return -1;
                    }
                    allocated |= 1u << k;
                    for (Py_ssize_t i = 0; i < n; i++) fill_absent(col, i);
                }
                if (col->kind == K_INT) {
                    if (!scan_number(c, &num) || !num.is_int || !num.int_ok) return 0;
                    ((int64_t *)col->buf)[n] = num.ival;
                } else if (col->kind == K_REAL) {
                    if (!scan_number(c, &num)) return 0;
                    ((double *)col->buf)[n] = num.dval;
                } else if (col->kind == K_NULLABLE_REAL) {
                    if (c->end - c->p >= 4 && memcmp(c->p, "null", 4) == 0) {
                        uint64_t bits = NULL_NAN_BITS;
                        memcpy((double *)col->buf + n, &bits, sizeof bits);
                        c->p += 4;
                    } else {
                        if (!scan_number(c, &num)) return 0;
                        ((double *)col->buf)[n] = num.dval;
                    }
                } else if (col->kind == K_BOOL || col->kind == K_BOOL01) {
                    unsigned char v;
                    if (c->end - c->p >= 4 && memcmp(c->p, "true", 4) == 0) {
                        v = 1;
                        c->p += 4;
                    } else if (c->end - c->p >= 5 && memcmp(c->p, "false", 5) == 0) {
                        v = 0;
                        c->p += 5;
                    } else if (col->kind == K_BOOL01 && scan_number(c, &num) && num.is_int && num.int_ok &&
                               (num.ival == 0 || num.ival == 1)) {
                        v = (unsigned char)num.ival;
                    } else {
                        return 0;
                    }
                    ((unsigned char *)col->buf)[n] = v;
                } else if (col->kind == K_RAW) {
                    const unsigned char *vs = c->p;
                    if (!skip_value(c)) return 0;
                    ((int64_t *)col->buf)[2 * n] = vs - c->start;
                    ((int64_t *)col->buf)[2 * n + 1] = c->p - c->start;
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
        if (required & ~seen) return 0;
        for (uint32_t missing = all & ~seen & (allocated | strs); missing; missing &= missing - 1) {
            int k = __builtin_ctz(missing);
            if (LIST_KIND(cols[k].kind)) {
                if (PyList_Append(cols[k].list, absent) < 0) return -1;
            } else if (!fill_absent(&cols[k], n)) {
                return 0;                      /* an optional box: not taken */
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

typedef struct {
    PyObject *key;          /* the array's key (str) */
    const char *name;
    Py_ssize_t len;
    PyObject *spec;
    column cols[MAX_KEYS];
    int ncols;
    Py_ssize_t nrows;       /* -1: not seen */
} table;

/* The table's columns as {name: bytearray | list} and {name: rows with the key}, keys that no row has left out. */
static PyObject *table_result(table *t) {
    PyObject *cols = PyDict_New(), *present = PyDict_New(), *out = NULL;
    if (!cols || !present) goto done;
    for (int k = 0; k < t->ncols; k++) {
        column *col = &t->cols[k];
        PyObject *name = PyTuple_GET_ITEM(PyTuple_GET_ITEM(t->spec, k), 0), *val, *cnt;
        if (col->present == 0) continue;
        if (LIST_KIND(col->kind)) {
            val = col->list;
            Py_INCREF(val);
        } else if (!(val = PyByteArray_FromStringAndSize(col->buf, (Py_ssize_t)(t->nrows * width_of(col->kind))))) {
            goto done;
        }
        int bad = PyDict_SetItem(cols, name, val) < 0;
        Py_DECREF(val);
        if (bad || !(cnt = PyLong_FromSsize_t(col->present))) goto done;
        bad = PyDict_SetItem(present, name, cnt) < 0;
        Py_DECREF(cnt);
        if (bad) goto done;
    }
    out = Py_BuildValue("(nOO)", t->nrows, cols, present);
done:
    Py_XDECREF(cols);
    Py_XDECREF(present);
    return out;
}

PyDoc_STRVAR(decode_doc,
"decode(data, arrays, other_keys, absent) -> None | (spans, tables)\n\n"
"data: a JSON document (bytes), an object whose arrays of flat rows are read into columns.\n"
"arrays: ((key, ((name, kind, required), ...)), ...): each array's key and its rows' keys, kind\n"
"0 integer (int64, absent INT64_MIN), 1 number (float64, absent NaN), 2 string (list, absent\n"
"`absent`), 3 four numbers (float64 x 4, required keys only), 4 number or null (float64, null\n"
"the NaN of bits 0x7ff8000000000001, absent the usual NaN), 6 true / false (uint8 1 / 0, absent\n"
"2), 7 true / false / 0 / 1 (as 6), 8 any value, unchecked: the caller parses it (int64 start and\n"
"end offsets into data; absent -1, -1); each array must be present.\n"
"other_keys: the other top-level keys allowed (a tuple of str), or None: any.\n"
"Returns None where it declines; else spans {key: (start, end)} of the other keys' raw values\n"
"(unchecked: the caller parses them) and tables {key: (rows, {name: bytearray | list},\n"
"{name: rows with the key})}.");

static PyObject *decode(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer view;
    PyObject *arrays, *other_keys, *absent;
    if (!PyArg_ParseTuple(args, "y*O!OO", &view, &PyTuple_Type, &arrays, &other_keys, &absent)) return NULL;
    PyObject *result = NULL, *spans = NULL, *tables = NULL;
    table tabs[MAX_ARRAYS];
    int ntabs = (int)PyTuple_GET_SIZE(arrays);
    memset(tabs, 0, sizeof tabs);
    if (ntabs > MAX_ARRAYS || (other_keys != Py_None && (!PyTuple_Check(other_keys) || PyTuple_GET_SIZE(other_keys) > 64))) {
        ntabs = 0;                                   /* nothing to free beyond tabs[] */
        PyErr_SetString(PyExc_ValueError, "too many arrays or keys");
        goto done;
    }
    for (int t = 0; t < ntabs; t++) {
        PyObject *spec;
        tabs[t].nrows = -1;
        if (!PyArg_ParseTuple(PyTuple_GET_ITEM(arrays, t), "UO!", &tabs[t].key, &PyTuple_Type, &spec)) goto done;
        if (!(tabs[t].name = PyUnicode_AsUTF8AndSize(tabs[t].key, &tabs[t].len))) goto done;
        tabs[t].spec = spec;
        if (PyTuple_GET_SIZE(spec) > MAX_KEYS) {     /* checked before ncols is set: free_columns reads it */
            PyErr_SetString(PyExc_ValueError, "too many keys");
            goto done;
        }
        tabs[t].ncols = (int)PyTuple_GET_SIZE(spec);
        for (int k = 0; k < tabs[t].ncols; k++) {
            column *col = &tabs[t].cols[k];
            PyObject *name;
            int kind, required;
            if (!PyArg_ParseTuple(PyTuple_GET_ITEM(spec, k), "Uip", &name, &kind, &required)) goto done;
            if (!(col->name = PyUnicode_AsUTF8AndSize(name, &col->len))) goto done;
            if (kind < K_INT || kind > K_RAW || kind == 5) {
                PyErr_SetString(PyExc_ValueError, "unknown kind");
                goto done;
            }
            col->kind = kind;
            col->required = required;
            if (LIST_KIND(kind) && !(col->list = PyList_New(0))) goto done;
        }
    }
    if (!(spans = PyDict_New())) goto done;

    cursor c = {(const unsigned char *)view.buf, (const unsigned char *)view.buf + view.len, (const unsigned char *)view.buf};
    skip_ws(&c);
    if (c.p >= c.end || *c.p != '{') goto decline;
    c.p++;
    skip_ws(&c);
    if (c.p < c.end && *c.p == '}') goto decline;
    for (;;) {
        const unsigned char *ks;
        Py_ssize_t kn;
        skip_ws(&c);
        if (!scan_plain_string(&c, &ks, &kn)) goto decline;
        skip_ws(&c);
        if (c.p >= c.end || *c.p != ':') goto decline;
        c.p++;
        skip_ws(&c);
        int t = 0;
        for (; t < ntabs; t++)
            if (tabs[t].len == kn && same_bytes(tabs[t].name, ks, kn)) break;
        if (t < ntabs) {
            if (tabs[t].nrows >= 0) goto decline;              /* duplicate */
            int st = parse_rows(&c, tabs[t].cols, tabs[t].ncols, absent, &tabs[t].nrows);
            if (st < 0) goto done;
            if (st == 0) goto decline;
        } else {
            PyObject *key = PyUnicode_DecodeUTF8((const char *)ks, kn, NULL);     /* ASCII: cannot fail */
            if (!key) goto done;
            int known = 1;
            if (other_keys != Py_None) {
                known = PySequence_Contains(other_keys, key);
                if (known < 0) {
                    Py_DECREF(key);
                    goto done;
                }
            }
            int dup = PyDict_Contains(spans, key);
            const unsigned char *vs = c.p;
            if (!known || dup || !skip_value(&c)) {
                Py_DECREF(key);
                if (dup < 0) goto done;
                goto decline;
            }
            PyObject *span = Py_BuildValue("(nn)", (Py_ssize_t)(vs - (const unsigned char *)view.buf),
                                           (Py_ssize_t)(c.p - (const unsigned char *)view.buf));
            int bad = !span || PyDict_SetItem(spans, key, span) < 0;
            Py_XDECREF(span);
            Py_DECREF(key);
            if (bad) goto done;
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
    if (c.p != c.end) goto decline;
    if (!(tables = PyDict_New())) goto done;
    for (int t = 0; t < ntabs; t++) {
        if (tabs[t].nrows < 0) goto decline;                  /* an array missing */
        PyObject *r = table_result(&tabs[t]);
        int bad = !r || PyDict_SetItem(tables, tabs[t].key, r) < 0;
        Py_XDECREF(r);
        if (bad) goto done;
    }
    result = PyTuple_Pack(2, spans, tables);
    goto done;
decline:
    result = Py_None;
    Py_INCREF(result);
done:
    for (int t = 0; t < ntabs; t++) free_columns(tabs[t].cols, tabs[t].ncols);
    Py_XDECREF(spans);
    Py_XDECREF(tables);
    PyBuffer_Release(&view);
    return result;
}

PyDoc_STRVAR(parse_number_doc,
"parse_number(text) -> float | int | None: one JSON number as the row decoder reads it (an int for\n"
"an integer within int64 other than INT64_MIN); None where it declines.");

static PyObject *parse_number(PyObject *self, PyObject *arg) {
    (void)self;
    Py_buffer view;
    if (PyObject_GetBuffer(arg, &view, PyBUF_SIMPLE) < 0) return NULL;
    cursor c = {(const unsigned char *)view.buf, (const unsigned char *)view.buf + view.len, (const unsigned char *)view.buf};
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
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rowjson(void) { return PyModule_Create(&module); }

/* libFuzzer harness of boatbench/_rowjson.c (build and run: tests/fuzz/run.sh).
 *
 * Feeds each input to decode() with the tracking and yaw submissions' and the COCO-video ground
 * truth's arrays and keys, and to parse_number();
 * aborts on a Python exception other than MemoryError, on columns whose length is not the row
 * count, and on a number whose value differs from CPython's correctly rounded
 * PyOS_string_to_double of the same text. ASan / UBSan catch the memory errors. */
#include "../../boatbench/_rowjson.c"

/* decode()'s arguments: the tracking and the yaw submission, the COCO-video ground truth (the
 * records' row_codes of boatbench.records, written out so that the harness needs no boatbench) */
static const char *SPECS =
    "T = (('video', 2, True), ('frame', 0, True), ('track_id', 0, True), ('bbox', 3, True),"
    "     ('score', 1, False), ('yaw', 1, False))\n"
    "Y = (('annotation_id', 0, False), ('video', 2, False), ('frame', 0, False), ('track_id', 0, False),"
    "     ('yaw', 1, True), ('elevation', 1, False), ('theta', 1, False), ('score', 1, False))\n"
    "I = (('id', 0, True), ('video_id', 0, False), ('frame_index', 0, False), ('file_name', 2, True),"
    "     ('width', 0, False), ('height', 0, False), ('meta', 8, False))\n"
    "A = (('id', 0, True), ('image_id', 0, True), ('video_id', 0, False), ('track_id', 0, False),"
    "     ('category_id', 0, False), ('bbox', 3, True), ('area', 4, False), ('yaw', 4, False),"
    "     ('heading', 4, False), ('ignore', 7, False), ('iscrowd', 6, False))"
    "     + tuple((k, 4, False) for k in 'abcdefghijklmno')\n"
    "ENV = ('dataset', 'split', 'task', 'method', 'yaw_bins')\n"
    "CALLS = [((('predictions', T),), ENV), ((('predictions', Y),), ENV),"
    "         ((('images', I), ('annotations', A)), None)]\n";

static PyObject *calls, *absent_marker;

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc;
    (void)argv;
    Py_InitializeEx(0);
    PyObject *ns = PyDict_New();
    PyDict_SetItemString(ns, "__builtins__", PyEval_GetBuiltins());
    PyObject *r = PyRun_String(SPECS, Py_file_input, ns, ns);
    if (!r) {
        PyErr_Print();
        abort();
    }
    Py_DECREF(r);
    calls = PyDict_GetItemString(ns, "CALLS");
    Py_INCREF(calls);
    absent_marker = PyTuple_New(0);
    return 0;
}

static void check_table(PyObject *table, PyObject *spec, Py_ssize_t size) {
    Py_ssize_t n = PyLong_AsSsize_t(PyTuple_GET_ITEM(table, 0));
    PyObject *cols = PyTuple_GET_ITEM(table, 1), *present = PyTuple_GET_ITEM(table, 2);
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(spec); k++) {
        PyObject *item = PyTuple_GET_ITEM(spec, k), *name = PyTuple_GET_ITEM(item, 0);
        long kind = PyLong_AsLong(PyTuple_GET_ITEM(item, 1));
        PyObject *col = PyDict_GetItem(cols, name), *cnt = PyDict_GetItem(present, name);
        if (!col) continue;
        Py_ssize_t c = PyLong_AsSsize_t(cnt);
        if (c <= 0 || c > n) abort();
        if (LIST_KIND(kind)) {
            if (PyList_GET_SIZE(col) != n) abort();
        } else if (PyByteArray_GET_SIZE(col) != n * (Py_ssize_t)width_of((int)kind)) {
            abort();
        } else if (kind == K_RAW) {             /* spans within the input, or -1, -1 */
            const int64_t *at = (const int64_t *)PyByteArray_AS_STRING(col);
            for (Py_ssize_t i = 0; i < n; i++)
                if (!((at[2 * i] == -1 && at[2 * i + 1] == -1) ||
                      (0 <= at[2 * i] && at[2 * i] < at[2 * i + 1] && at[2 * i + 1] <= size)))
                    abort();
        }
    }
}

static void check_result(PyObject *r, PyObject *arrays, Py_ssize_t size) {
    if (!r) {
        if (PyErr_ExceptionMatches(PyExc_MemoryError)) {
            PyErr_Clear();
            return;
        }
        PyErr_Print();
        abort();
    }
    if (r == Py_None) return;
    PyObject *tables = PyTuple_GET_ITEM(r, 1);
    for (Py_ssize_t t = 0; t < PyTuple_GET_SIZE(arrays); t++) {
        PyObject *a = PyTuple_GET_ITEM(arrays, t);
        PyObject *table = PyDict_GetItem(tables, PyTuple_GET_ITEM(a, 0));
        if (!table) abort();
        check_table(table, PyTuple_GET_ITEM(a, 1), size);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    PyObject *b = PyBytes_FromStringAndSize((const char *)data, (Py_ssize_t)size);
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(calls); i++) {
        PyObject *call = PyList_GET_ITEM(calls, i), *arrays = PyTuple_GET_ITEM(call, 0);
        PyObject *args = Py_BuildValue("(OOOO)", b, arrays, PyTuple_GET_ITEM(call, 1), absent_marker);
        PyObject *r = decode(NULL, args);
        check_result(r, arrays, (Py_ssize_t)size);
        Py_XDECREF(r);
        Py_DECREF(args);
    }
    PyObject *num = parse_number(NULL, b);
    if (!num) abort();
    if (PyFloat_Check(num) && size < 900) {
        char buf[1000];
        memcpy(buf, data, size);
        buf[size] = 0;
        char *end;
        double want = PyOS_string_to_double(buf, &end, NULL);
        double got = PyFloat_AS_DOUBLE(num);
        if (memcmp(&want, &got, sizeof got) != 0) {
            fprintf(stderr, "number %s: got %.17g, want %.17g\n", buf, got, want);
            abort();
        }
    }
    Py_DECREF(num);
    Py_DECREF(b);
    return 0;
}

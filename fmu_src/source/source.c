/*
 * The SignalSource FMU behind the FMI layer's contract (../fmi/instance.h): it plays a table of
 * sampled values, read at instantiation from resources/signals.csv, on its 15 outputs.
 *
 * The table (docs/fmu.md, "The signal-source FMU"):
 *   - text, one row a line, fields separated by commas; blank lines and lines that start with '#'
 *     are skipped;
 *   - the first other line is the header: "time", then each output name exactly once, in any order
 *     (a name may be in double quotes);
 *   - every further line holds as many numbers as the header has names: finite, in C's strtod
 *     syntax (the shortest round-trip repr of a double reads back bit for bit); time [s] increases
 *     strictly from row to row; at least one row.
 * A bad file refuses the instantiation (NULL) with an error naming the file, the line and what is
 * wrong.
 *
 * The outputs at time t: with interpolation = 0 (the default) the row at or before t
 * (sample-and-hold), with interpolation = 1 the straight line between the rows around t. A time
 * within TIME_TOL of a row's time is that row's time (the row's values exactly, in both modes);
 * before the first row the outputs are the first row's, after the last row the last row's.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

#define ROW (1 + SOURCE_NY) /* doubles a row: time, then the outputs */
#define LINE_MAX_CHARS 8192
#define TIME_TOL(t) (1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0))

#define OUT(name) {name, TYPE_REAL, VAR_OUTPUT, 0}

/* By value reference (config.h); the model descriptions list the same. */
static const Variable variables[VR_COUNT] = {
    OUT("phi_ref"), OUT("theta_ref"), OUT("psi_ref"),
    OUT("phi_dot_ref"), OUT("theta_dot_ref"), OUT("psi_dot_ref"),
    OUT("phi_ddot_ref"), OUT("theta_ddot_ref"), OUT("psi_ddot_ref"),
    OUT("tau_d_phi"), OUT("tau_d_theta"), OUT("tau_d_psi"), OUT("h_phi"), OUT("h_theta"), OUT("h_psi"),
    {"interpolation", TYPE_INTEGER, VAR_PARAMETER, 0},
    {"time", TYPE_REAL, VAR_INDEPENDENT, 0},
};

const Variable *model_variable(unsigned int vr)
{
    return vr < (unsigned int)VR_COUNT ? &variables[vr] : NULL;
}

void model_reset(ModelData *m)
{
    m->interpolation = 0; /* the table read at instantiation stays */
}

const char *model_check(const ModelData *m, unsigned int vr, double value)
{
    (void)m;
    return vr != SVR_INTERPOLATION || value == 0.0 || value == 1.0
               ? NULL : "must be 0 (sample-and-hold) or 1 (linear interpolation)";
}

void model_set(Instance *inst, unsigned int vr, double value)
{
    (void)vr; /* the only settable variable */
    inst->d.model.interpolation = (int)value;
}

Status model_exit_initialization(Instance *inst, const char *function)
{
    (void)inst;
    (void)function;
    return STATUS_OK;
}

/* ---- playing the table ---------------------------------------------------------------------------- */

/* The last row whose time is at or before t (a time within TIME_TOL of t counts); 0 before the first. */
static size_t row_at(const ModelData *m, double t)
{
    size_t lo = 0, hi = m->n_rows; /* rows[lo] <= t + tol < rows[hi] */
    const double limit = t + TIME_TOL(t);
    while (hi - lo > 1) {
        const size_t mid = lo + (hi - lo) / 2;
        if (m->rows[mid * ROW] <= limit) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}

static double output_at(const ModelData *m, double t, size_t i, int y)
{
    const double *a = &m->rows[i * ROW];
    const double *b = a + ROW;
    if (m->interpolation == 0 || i + 1 >= m->n_rows || fabs(t - a[0]) <= TIME_TOL(t) || t < a[0]) {
        return a[1 + y];
    }
    return a[1 + y] + (t - a[0]) / (b[0] - a[0]) * (b[1 + y] - a[1 + y]);
}

Status model_get(Instance *inst, const char *function, const unsigned int vr[], size_t n, double value[])
{
    const ModelData *m = &inst->d.model;
    const size_t i = row_at(m, inst->d.time);
    size_t k;
    (void)function;
    for (k = 0; k < n; k++) {
        if (vr[k] < SOURCE_NY) {
            value[k] = output_at(m, inst->d.time, i, (int)vr[k]);
        } else if (vr[k] == SVR_INTERPOLATION) {
            value[k] = (double)m->interpolation;
        }
    }
    return STATUS_OK;
}

Status model_do_step(Instance *inst, const char *function, double current_point, double step_size,
                     int commit_early_end, int *ended_early, double *t_end, char *early_reason, size_t reason_size)
{
    (void)commit_early_end; /* a table never ends a step early */
    (void)early_reason;
    (void)reason_size;
    *ended_early = 0;
    *t_end = inst->d.time;
    if (inst_check_step(inst, function, current_point, step_size) != STATUS_OK) {
        return STATUS_ERROR;
    }
    inst->d.time = current_point + step_size; /* one addition, as both standards recommend */
    *t_end = inst->d.time;
    return STATUS_OK;
}

/* ---- reading the table ---------------------------------------------------------------------------- */

typedef struct {
    Instance *inst;
    const char *function;
    const char *path;
    unsigned long line;
    int column_of[ROW]; /* header column j holds output column_of[j] (-1: time) */
    size_t n_columns;
    size_t capacity;     /* rows allocated */
} Reader;

static Status bad(Reader *r, const char *what, const char *detail)
{
    return inst_fail(r->inst, "%s: %s line %lu: %s%s.", r->function, r->path, r->line, what, detail);
}

/* The next field of *p (up to ',' or the line's end), blanks and double quotes trimmed; *p moves on. */
static char *next_field(char **p)
{
    char *start = *p, *end;
    char *comma = strchr(start, ',');
    *p = comma != NULL ? comma + 1 : NULL;
    end = comma != NULL ? comma : start + strlen(start);
    while (start < end && (*start == ' ' || *start == '\t' || *start == '"')) {
        start++;
    }
    while (end > start && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '"' || end[-1] == '\r'
                           || end[-1] == '\n')) {
        end--;
    }
    *end = '\0';
    return start;
}

static Status read_header(Reader *r, char *line)
{
    char *p = line;
    int seen[SOURCE_NY] = {0};
    int y;
    char detail[256];
    r->n_columns = 0;
    while (p != NULL) {
        const char *name = next_field(&p);
        int found = r->n_columns == 0 && strcmp(name, "time") == 0 ? -1 : -2;
        for (y = 0; found == -2 && r->n_columns > 0 && y < SOURCE_NY; y++) {
            found = strcmp(name, variables[y].name) == 0 ? y : -2;
        }
        snprintf(detail, sizeof(detail), "\"%.100s\"", name);
        if (r->n_columns >= ROW) {
            return bad(r, "more columns than time and the 15 outputs: ", detail);
        }
        if (found == -2) {
            return bad(r, r->n_columns == 0 ? "the header must start with \"time\", not " : "unknown column ", detail);
        }
        if (found >= 0 && seen[found]++) {
            return bad(r, "a column twice: ", detail);
        }
        r->column_of[r->n_columns++] = found;
    }
    for (y = 0; y < SOURCE_NY; y++) {
        if (!seen[y]) {
            snprintf(detail, sizeof(detail), "\"%s\" (the header names time and each output once)", variables[y].name);
            return bad(r, "the header lacks column ", detail);
        }
    }
    return STATUS_OK;
}

static Status read_row(Reader *r, char *line, ModelData *m)
{
    double *row;
    char *p = line, detail[256];
    size_t j;
    if (m->n_rows == r->capacity) {
        const size_t capacity = r->capacity > 0 ? 2 * r->capacity : 256;
        double *grown = (double *)realloc(m->rows, capacity * ROW * sizeof(double));
        if (grown == NULL) {
            return bad(r, "out of memory", "");
        }
        m->rows = grown;
        r->capacity = capacity;
    }
    row = &m->rows[m->n_rows * ROW];
    for (j = 0; j < r->n_columns; j++) {
        const char *field = p != NULL ? next_field(&p) : NULL;
        char *end = NULL;
        double v;
        if (field == NULL) {
            snprintf(detail, sizeof(detail), "%lu fields, the header has %lu", (unsigned long)j,
                     (unsigned long)r->n_columns);
            return bad(r, detail, "");
        }
        v = strtod(field, &end);
        snprintf(detail, sizeof(detail), "column %lu (%s): \"%.60s\"", (unsigned long)j + 1,
                 r->column_of[j] < 0 ? "time" : variables[r->column_of[j]].name, field);
        if (end == field || *end != '\0') {
            return bad(r, detail, " is not a number");
        }
        if (!isfinite(v)) {
            return bad(r, detail, " is not finite");
        }
        row[1 + r->column_of[j]] = v; /* time (-1) lands in row[0] */
    }
    if (p != NULL) {
        snprintf(detail, sizeof(detail), "more fields than the header's %lu", (unsigned long)r->n_columns);
        return bad(r, detail, "");
    }
    if (m->n_rows > 0 && !(row[0] > row[-ROW])) {
        snprintf(detail, sizeof(detail), "time %.17g s is not after the previous row's %.17g s (time must increase "
                 "strictly)", row[0], row[-ROW]);
        return bad(r, detail, "");
    }
    m->n_rows++;
    return STATUS_OK;
}

static Status read_table(Reader *r, FILE *f, ModelData *m)
{
    char line[LINE_MAX_CHARS];
    int have_header = 0;
    while (fgets(line, sizeof(line), f) != NULL) {
        const size_t length = strlen(line);
        r->line++;
        if (length + 1 == sizeof(line) && line[length - 1] != '\n') {
            return bad(r, "longer than 8191 characters", "");
        }
        if (line[strspn(line, " \t\r\n")] == '\0' || line[0] == '#') {
            continue;
        }
        if ((have_header ? read_row(r, line, m) : read_header(r, line)) != STATUS_OK) {
            return STATUS_ERROR;
        }
        have_header = 1;
    }
    if (ferror(f)) {
        return bad(r, "a read error", "");
    }
    if (m->n_rows == 0) {
        return bad(r, have_header ? "no data rows after the header" : "no header (time, then the outputs)", "");
    }
    return STATUS_OK;
}

Status model_load_resources(Instance *inst, const char *function, const char *resource_dir)
{
    Reader r;
    FILE *f;
    char *path = (char *)malloc(strlen(resource_dir) + sizeof(SOURCE_TABLE_FILE) + 1);
    Status status;
    if (path == NULL) {
        return inst_fail(inst, "%s: out of memory.", function);
    }
    strcpy(path, resource_dir);
    if (path[0] != '\0' && path[strlen(path) - 1] != '/') {
        strcat(path, "/");
    }
    strcat(path, SOURCE_TABLE_FILE);
    f = fopen(path, "r");
    if (f == NULL) {
        status = inst_fail(inst, "%s: cannot open the signal table %s: %s.", function, path, strerror(errno));
        free(path);
        return status;
    }
    memset(&r, 0, sizeof(r));
    r.inst = inst;
    r.function = function;
    r.path = path;
    status = read_table(&r, f, &inst->d.model);
    fclose(f);
    if (status == STATUS_OK) {
        inst_debug(inst, CAT_EVENTS, "%s: %lu rows from %s (t = %.17g .. %.17g s).", function,
                   (unsigned long)inst->d.model.n_rows, path, inst->d.model.rows[0],
                   inst->d.model.rows[(inst->d.model.n_rows - 1) * ROW]);
    }
    free(path);
    return status;
}

void model_free_resources(ModelData *m)
{
    free(m->rows);
    m->rows = NULL;
    m->n_rows = 0;
}

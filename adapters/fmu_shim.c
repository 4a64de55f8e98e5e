/* FMI 2.0 co-simulation binary of a warp_isph FMU that runs the model in a separate Python process.
 *
 * fmi2Instantiate starts `<python> -m warp_isph.adapters.fmu_worker <resources>` (python from the
 * environment variable WARP_ISPH_FMU_PYTHON, else resources/python.txt, the interpreter that built
 * the FMU) and FMI calls become lines on its stdin; the worker answers each with zero or more
 * log lines "L <status> <category> <message>" and one result line "R <status> <values...>".
 * fmi2SetReal of inputs is kept here and sent with the next call (fmi2DoStep carries it), and the
 * answers of fmi2ExitInitializationMode and fmi2DoStep carry every Real output, so fmi2GetReal of
 * outputs needs no round trip: one per communication step. An answer is polled for up to
 * WARP_ISPH_FMU_SPIN_US microseconds (default 200; 0: always a blocking read) before the read blocks, and
 * the worker polls for its next command the same way: a short step (the reduced-order model's) then
 * costs no scheduler wake-ups; after a longer wait the next read blocks at once.
 * Strings travel percent-encoded, numbers as %.17g, the step's input values and the outputs in the
 * answers of fmi2ExitInitializationMode and fmi2DoStep as the hexadecimal bytes of native doubles
 * (exact, and quicker to write and read: the worker runs on the host's machine). The host never loads libpython: no Python
 * finalisation runs in it, a solver crash stays in the worker (the call then returns fmi2Fatal),
 * and every status is the worker's (fmi2Error for bad parameters at initialisation, for an
 * unknown value reference or a write to an output; fmi2Discard for a step the solver refuses).
 */
#include "fmu_shim_protocol.h"

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String uri,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    Inst *c = calloc(1, sizeof(Inst));
    snprintf(c->name, sizeof c->name, "%s", name ? name : "warp_isph");
    c->logger = cb ? cb->logger : NULL;
    c->env = cb ? cb->componentEnvironment : NULL;
    if (type != fmi2CoSimulation) {
        log_to_host(c, fmi2Error, "logStatusError", "this FMU supports co-simulation only");
        free(c); return NULL;
    }
    char res[4096];
    uri_path(resources_path(uri ? uri : "."), res, sizeof res);
    char *python = find_python(res);
    int in[2], out[2];
    if (pipe(in) || pipe(out)) { free(python); free(c); return NULL; }
    pid_t pid = fork();
    if (pid == 0) {
        dup2(in[0], 0); dup2(out[1], 1);
        close(in[0]); close(in[1]); close(out[0]); close(out[1]);
        execlp(python, python, "-m", "warp_isph.adapters.fmu_worker", res, (char *)NULL);
        fprintf(stderr, "warp_isph FMU: cannot start %s: %s\n", python, strerror(errno));
        _exit(127);
    }
    close(in[0]); close(out[1]);
    free(python);
    if (pid < 0) { free(c); return NULL; }
    signal(SIGPIPE, SIG_IGN);
    c->pid = pid;
    c->to = fdopen(in[1], "w");
    c->from = out[0];
    const char *spin = getenv("WARP_ISPH_FMU_SPIN_US");     /* not a number: the default, as the worker */
    char *end = NULL;
    long us = spin && *spin ? strtol(spin, &end, 10) : 200;
    if (spin && *spin && (end == spin || *end)) us = 200;
    c->spin_ns = 1000L * (us > 0 ? us : 0);
    c->spin = c->spin_ns > 0;
    fprintf(c->to, "I "); encode(c->to, c->name); fputc(' ', c->to); encode(c->to, guid ? guid : "");
    fmi2Status st = send_raw(c, " %d", loggingOn ? 1 : 0);
    if (st > fmi2Warning) {
        fmi2FreeInstance(c);
        return NULL;
    }
    char *p = payload(c);                   /* the Real inputs and outputs: " n vr... n vr..." */
    c->in_vr = read_vrs(&p, &c->n_in);
    c->out_vr = read_vrs(&p, &c->n_out);
    c->out_val = calloc(c->n_out ? c->n_out : 1, sizeof(double));
    c->pend_vr = calloc(c->n_in ? c->n_in : 1, sizeof(unsigned));
    c->pend_val = calloc(c->n_in ? c->n_in : 1, sizeof(double));
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Inst *c = comp;
    if (!c) return;
    if (!c->dead) { flush(c); fputs("Q\n", c->to); fflush(c->to); }
    fclose(c->to); close(c->from);
    int status; waitpid(c->pid, &status, 0);
    for (size_t i = 0; i < c->nstrings; i++) free(c->strings[i]);
    free(c->strings); free(c->line); free(c->rbuf); free(c->blob);
    free(c->in_vr); free(c->out_vr); free(c->out_val); free(c->pend_vr); free(c->pend_val);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)cats; (void)n; return send(c, "G %d", on ? 1 : 0);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    return send(c, "S %d %.17g %.17g %d %.17g", tolDef ? 1 : 0, tol, start, stopDef ? 1 : 0, stop);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return send(c, "E"); }
fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Inst *c = comp;
    fmi2Status st = send(c, "X");
    if (st <= fmi2Warning) read_outputs(c, payload(c));
    return st;
}
fmi2Status fmi2Terminate(fmi2Component c) { return send(c, "T"); }
fmi2Status fmi2Reset(fmi2Component c) { return send(c, "Z"); }

static fmi2Status put_vrs(Inst *c, const fmi2ValueReference vr[], size_t n) {
    for (size_t i = 0; i < n; i++) fprintf(c->to, " %u", (unsigned)vr[i]);
    return fmi2OK;
}

/* A get request (op "GR", "GI", "GB", "GS") for n references, the held inputs sent first; on
   success *values points at the answer's space-separated values. */
static fmi2Status get_request(Inst *c, const char *op, const fmi2ValueReference vr[], size_t n, char **values) {
    if (flush(c) > fmi2Warning) return fmi2Fatal;
    fprintf(c->to, "%s %zu", op, n); put_vrs(c, vr, n);
    fmi2Status st = send_raw(c, "");
    if (st <= fmi2Warning) *values = payload(c);
    return st;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *c = comp; if (!c || c->dead) return fmi2Fatal;
    if (c->out_valid) {                     /* outputs after a step: from the cache, no round trip */
        size_t k = 0;
        for (; k < n; k++) { long at = find(c->out_vr, c->n_out, vr[k]); if (at < 0) break; v[k] = c->out_val[at]; }
        if (k == n) return fmi2OK;
    }
    char *p;
    fmi2Status st = get_request(c, "GR", vr, n, &p);
    if (st <= fmi2Warning) for (size_t i = 0; i < n; i++) v[i] = strtod(p, &p);
    return st;
}
fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    char *p;
    fmi2Status st = get_request(comp, "GI", vr, n, &p);
    if (st <= fmi2Warning) for (size_t i = 0; i < n; i++) v[i] = (fmi2Integer)strtol(p, &p, 10);
    return st;
}
fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    char *p;
    fmi2Status st = get_request(comp, "GB", vr, n, &p);
    if (st <= fmi2Warning) for (size_t i = 0; i < n; i++) v[i] = (fmi2Boolean)strtol(p, &p, 10);
    return st;
}
fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Inst *c = comp;
    char *p;
    fmi2Status st = get_request(c, "GS", vr, n, &p);
    if (st > fmi2Warning) return st;
    for (size_t i = 0; i < c->nstrings; i++) free(c->strings[i]);
    free(c->strings);
    c->strings = calloc(n ? n : 1, sizeof(char *)); c->nstrings = n;
    for (size_t i = 0; i < n; i++) {
        while (*p == ' ') p++;
        char *q = p; while (*q && *q != ' ') q++;
        c->strings[i] = decode(p, (size_t)(q - p));
        v[i] = c->strings[i];
        p = q;
    }
    return st;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *c = comp; if (!c || c->dead) return fmi2Fatal;
    size_t k = 0;
    for (; k < n && find(c->in_vr, c->n_in, vr[k]) >= 0; k++) {}
    if (k == n) {                           /* inputs: kept here, sent with the next call */
        for (k = 0; k < n; k++) {
            long at = find(c->pend_vr, c->n_pend, vr[k]);
            if (at < 0) { at = (long)c->n_pend++; c->pend_vr[at] = vr[k]; }
            c->pend_val[at] = v[k];
        }
        for (k = 0; k < n; k++) {           /* an input read back is the value just set */
            long at = find(c->out_vr, c->n_out, vr[k]);
            if (at >= 0) c->out_val[at] = v[k];
        }
        return fmi2OK;
    }
    if (flush(c) > fmi2Warning) return fmi2Fatal;
    c->out_valid = 0;
    fprintf(c->to, "SR %zu", n); put_vrs(c, vr, n);
    for (size_t i = 0; i < n; i++) fprintf(c->to, " %.17g", v[i]);
    return send_raw(c, "");
}
fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Inst *c = comp; if (flush(c) > fmi2Warning) return fmi2Fatal;
    c->out_valid = 0;
    fprintf(c->to, "SI %zu", n); put_vrs(c, vr, n);
    for (size_t i = 0; i < n; i++) fprintf(c->to, " %d", (int)v[i]);
    return send_raw(c, "");
}
fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Inst *c = comp; if (flush(c) > fmi2Warning) return fmi2Fatal;
    c->out_valid = 0;
    fprintf(c->to, "SB %zu", n); put_vrs(c, vr, n);
    for (size_t i = 0; i < n; i++) fprintf(c->to, " %d", v[i] ? 1 : 0);
    return send_raw(c, "");
}
fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Inst *c = comp; if (flush(c) > fmi2Warning) return fmi2Fatal;
    c->out_valid = 0;
    fprintf(c->to, "SS %zu", n); put_vrs(c, vr, n);
    for (size_t i = 0; i < n; i++) { fputc(' ', c->to); encode(c->to, v[i]); }
    return send_raw(c, "");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Inst *c = comp; if (!c || c->dead) return fmi2Fatal;
    fprintf(c->to, "D %.17g %.17g %d", t, h, noSetPrior ? 1 : 0);
    write_pending_hex(c);
    c->out_valid = 0;
    fmi2Status st = send_raw(c, "");
    if (st <= fmi2Warning) read_outputs(c, payload(c));
    return st;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

static fmi2Status status_query(Inst *c, int kind) { return send(c, "ST %d", kind); }
/* fmi2Get<Type>Status: the worker's answer to "ST <kind>", read by PARSE(text) into *v */
#define STATUS_GETTER(NAME, TYPE, PARSE)                                          \
    fmi2Status NAME(fmi2Component c, const fmi2StatusKind k, TYPE *v) {           \
        fmi2Status st = status_query(c, (int)k);                                  \
        if (st <= fmi2Warning && v) *v = (TYPE)PARSE(payload(c));                 \
        return st;                                                                \
    }
static long parse_long(const char *s) { return strtol(s, NULL, 10); }
static double parse_double(const char *s) { return strtod(s, NULL); }
STATUS_GETTER(fmi2GetStatus, fmi2Status, parse_long)
STATUS_GETTER(fmi2GetRealStatus, fmi2Real, parse_double)
STATUS_GETTER(fmi2GetIntegerStatus, fmi2Integer, parse_long)
STATUS_GETTER(fmi2GetBooleanStatus, fmi2Boolean, parse_long)
#undef STATUS_GETTER
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Inst *c = comp;
    long id = (state && *state) ? (long)(intptr_t)*state : 0;
    fmi2Status st = send(c, "GF %ld", id);
    if (st <= fmi2Warning) *state = (fmi2FMUstate)(intptr_t)strtol(payload(c), NULL, 10);
    return st;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { return send(c, "SF %ld", (long)(intptr_t)state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!state || !*state) return fmi2OK;
    fmi2Status st = send(c, "FF %ld", (long)(intptr_t)*state);
    *state = NULL;
    return st;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    Inst *c = comp;
    fmi2Status st = send(c, "SZ %ld", (long)(intptr_t)state);
    if (st > fmi2Warning) return st;
    char *p = payload(c);
    while (*p == ' ') p++;
    size_t n = strlen(p) / 2;
    free(c->blob); c->blob = malloc(n ? n : 1); c->nblob = n;
    for (size_t i = 0; i < n; i++) { unsigned v; sscanf(p + 2 * i, "%2x", &v); c->blob[i] = (unsigned char)v; }
    *size = n;
    return st;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte buf[], size_t size) {
    Inst *c = comp; (void)state;
    if (!c->blob || size < c->nblob) return fmi2Error;
    memcpy(buf, c->blob, c->nblob);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte buf[], size_t size, fmi2FMUstate *state) {
    Inst *c = comp; if (flush(c) > fmi2Warning) return fmi2Fatal;
    fputs("DZ ", c->to);
    for (size_t i = 0; i < size; i++) fprintf(c->to, "%02x", (unsigned char)buf[i]);
    fmi2Status st = send_raw(c, "");
    if (st <= fmi2Warning) *state = (fmi2FMUstate)(intptr_t)strtol(payload(c), NULL, 10);
    return st;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value; return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value; return fmi2Error;
}

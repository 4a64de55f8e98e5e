/* The worker protocol of fmu_shim.c (one translation unit: this header is included there once):
 * the FMU instance, percent-encoding of strings, calls sent as lines to the worker's stdin with
 * the buffered inputs first, answers read back (log lines forwarded to the host's logger, the
 * result line kept), and where the Python interpreter and the resources folder are.
 */
#ifndef WARP_ISPH_FMU_SHIM_PROTOCOL_H
#define WARP_ISPH_FMU_SHIM_PROTOCOL_H

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fmi2_shim.h"

typedef struct {
    pid_t pid;
    FILE *to;
    int from;          /* the worker's stdout, read through rbuf */
    char *rbuf;
    size_t rlen, rpos, rcap, rscan;   /* rbuf[rpos, rscan) holds no newline */
    long spin_ns;      /* how long to poll for an answer before blocking (WARP_ISPH_FMU_SPIN_US) */
    int spin;          /* 0 after an answer that took longer than spin_ns: block at once next time */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[256];
    int dead;
    char *line;        /* the last result line's payload */
    size_t cap;
    char **strings;    /* fmi2GetString results, valid until the next call */
    size_t nstrings;
    unsigned char *blob; /* serialized state of the last fmi2SerializedFMUstateSize */
    size_t nblob;
    unsigned *in_vr, *out_vr;   /* Real inputs (fmi2SetReal buffered here until fmi2DoStep) and outputs */
    size_t n_in, n_out;
    double *out_val;            /* the outputs after the last step (fmi2GetReal answered from here) */
    int out_valid;
    unsigned *pend_vr;          /* inputs set since the last call that reached the worker */
    double *pend_val;
    size_t n_pend;
} Inst;

static void encode(FILE *f, const char *s) {
    for (; s && *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch <= ' ' || ch == '%' || ch >= 127) fprintf(f, "%%%02X", ch); else fputc(ch, f);
    }
    fputc('.', f);     /* an empty string is "." */
}

static char *decode(const char *s, size_t n) {
    char *out = malloc(n + 1);
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '%' && i + 2 < n + 1) {
            unsigned v; sscanf(s + i + 1, "%2X", &v); out[k++] = (char)v; i += 2;
        } else out[k++] = s[i];
    }
    if (k && out[k - 1] == '.') k--;
    out[k] = 0;
    return out;
}

static void log_to_host(Inst *c, int status, const char *cat, const char *msg) {
    if (!c->logger) return;
    /* the message is the format string (hosts print it as such): '%' doubled, no arguments */
    size_t n = strlen(msg), k = 0;
    char *fmt = malloc(2 * n + 1);
    for (size_t i = 0; i < n; i++) { fmt[k++] = msg[i]; if (msg[i] == '%') fmt[k++] = '%'; }
    fmt[k] = 0;
    c->logger(c->env, c->name, (fmi2Status)status, cat, fmt);
    free(fmt);
}

static long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000000000L + t.tv_nsec;
}

/* The next line of the worker's output into c->line (without its newline); its length, or -1 at
   the end of the output. A short answer (a reduced-order model's step) is polled for up to
   spin_ns before the read blocks, which saves the two scheduler wake-ups of a blocking pipe read;
   after an answer that took longer, the next read blocks at once (a long step costs no polling). */
static ssize_t read_line(Inst *c) {
    long start = -1;
    for (;;) {
        size_t from = c->rscan > c->rpos ? c->rscan : c->rpos;      /* a long line: linear time */
        char *nl = c->rlen > from ? memchr(c->rbuf + from, '\n', c->rlen - from) : NULL;
        if (nl) {
            size_t n = (size_t)(nl - (c->rbuf + c->rpos));
            if (n + 1 > c->cap) { c->cap = 2 * (n + 1); c->line = realloc(c->line, c->cap); }
            memcpy(c->line, c->rbuf + c->rpos, n);
            c->line[n] = 0;
            c->rpos += n + 1;
            c->rscan = c->rpos;
            if (start >= 0 && c->spin_ns > 0) c->spin = now_ns() - start <= c->spin_ns;
            return (ssize_t)n;
        }
        c->rscan = c->rlen;
        if (c->rpos) {
            memmove(c->rbuf, c->rbuf + c->rpos, c->rlen - c->rpos);
            c->rlen -= c->rpos; c->rscan -= c->rpos; c->rpos = 0;
        }
        if (c->rlen + 4096 > c->rcap) { c->rcap = 2 * c->rcap + 65536; c->rbuf = realloc(c->rbuf, c->rcap); }
        if (start < 0) start = now_ns();
        if (c->spin) {
            struct pollfd q = {c->from, POLLIN, 0};
            while (poll(&q, 1, 0) == 0 && now_ns() - start < c->spin_ns) {}
        }
        ssize_t got = read(c->from, c->rbuf + c->rlen, c->rcap - c->rlen);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) return -1;
        c->rlen += (size_t)got;
    }
}

/* Reads the worker's answer: forwards its log lines, keeps the result line; returns its status. */
static fmi2Status answer(Inst *c) {
    for (;;) {
        ssize_t n = read_line(c);
        if (n < 0) {
            c->dead = 1;
            log_to_host(c, fmi2Fatal, "logStatusFatal", "the warp_isph worker process ended (see its stderr)");
            return fmi2Fatal;
        }
        if (c->line[0] == 'L') {
            int st = 0; char cat[128] = {0}; int off = 0;
            if (sscanf(c->line, "L %d %127s %n", &st, cat, &off) >= 2) {
                char *m = decode(c->line + off, strlen(c->line + off));
                char *k = decode(cat, strlen(cat));
                log_to_host(c, st, k, m);
                free(m); free(k);
            }
        } else if (c->line[0] == 'R') {
            int st = fmi2Fatal;
            sscanf(c->line, "R %d", &st);
            return (fmi2Status)st;
        }
    }
}

static fmi2Status vsend_raw(Inst *c, const char *fmt, va_list ap) {
    if (!c || c->dead) return fmi2Fatal;
    vfprintf(c->to, fmt, ap);
    fputc('\n', c->to);
    if (fflush(c->to) != 0) { c->dead = 1; return fmi2Fatal; }
    return answer(c);
}

static fmi2Status send_raw(Inst *c, const char *fmt, ...) {
    va_list ap; va_start(ap, fmt); fmi2Status st = vsend_raw(c, fmt, ap); va_end(ap); return st;
}

static void write_pending(Inst *c) {       /* " n vr... v..." of the buffered inputs */
    fprintf(c->to, " %zu", c->n_pend);
    for (size_t i = 0; i < c->n_pend; i++) fprintf(c->to, " %u", c->pend_vr[i]);
    for (size_t i = 0; i < c->n_pend; i++) fprintf(c->to, " %.17g", c->pend_val[i]);
    c->n_pend = 0;
}

/* Sends the buffered inputs before any other call reaches the worker (calls stay in order). */
static fmi2Status flush(Inst *c) {
    if (!c || c->dead) return fmi2Fatal;
    if (!c->n_pend) return fmi2OK;
    fputs("SR", c->to);
    write_pending(c);
    return send_raw(c, "");
}

static fmi2Status send(Inst *c, const char *fmt, ...) {
    fmi2Status st = flush(c);
    if (st > fmi2Warning) return st;
    c->out_valid = 0;
    va_list ap; va_start(ap, fmt); st = vsend_raw(c, fmt, ap); va_end(ap); return st;
}

static long find(const unsigned *a, size_t n, unsigned vr) {
    for (size_t i = 0; i < n; i++) if (a[i] == vr) return (long)i;
    return -1;
}

/* " n vr... HEX" of the buffered inputs for fmi2DoStep: HEX the bytes of the n native doubles in
   hexadecimal ("." for none), exact and quicker to write and to read than %.17g */
static void write_pending_hex(Inst *c) {
    static const char digit[] = "0123456789abcdef";
    fprintf(c->to, " %zu", c->n_pend);
    for (size_t i = 0; i < c->n_pend; i++) fprintf(c->to, " %u", c->pend_vr[i]);
    fputc(' ', c->to);
    if (!c->n_pend) fputc('.', c->to);
    for (size_t i = 0; i < c->n_pend; i++) {
        unsigned char b[8]; char hex[16];
        memcpy(b, &c->pend_val[i], 8);
        for (int k = 0; k < 8; k++) { hex[2 * k] = digit[b[k] >> 4]; hex[2 * k + 1] = digit[b[k] & 15]; }
        fwrite(hex, 1, 16, c->to);
    }
    c->n_pend = 0;
}

static int hex_digit(char ch) {
    return ch >= '0' && ch <= '9' ? ch - '0' : ch >= 'a' && ch <= 'f' ? ch - 'a' + 10
         : ch >= 'A' && ch <= 'F' ? ch - 'A' + 10 : -1;
}

/* The output values after a result's status: the hexadecimal bytes of n_out native doubles (a
   value the answer does not carry whole reads NaN). */
static void read_outputs(Inst *c, char *p) {
    while (*p == ' ') p++;
    for (size_t i = 0; i < c->n_out; i++) {
        unsigned char b[8];
        int k = 0;
        for (; k < 8; k++) {
            int hi = hex_digit(p[0]), lo = hi < 0 ? -1 : hex_digit(p[1]);
            if (lo < 0) break;
            b[k] = (unsigned char)(hi << 4 | lo);
            p += 2;
        }
        if (k == 8) memcpy(&c->out_val[i], b, 8); else c->out_val[i] = NAN;
    }
    c->out_valid = 1;
}

static unsigned *read_vrs(char **p, size_t *n) {
    *n = (size_t)strtoul(*p, p, 10);
    unsigned *v = calloc(*n ? *n : 1, sizeof(unsigned));
    for (size_t i = 0; i < *n; i++) v[i] = (unsigned)strtoul(*p, p, 10);
    return v;
}

/* the values after "R <status>" */
static char *payload(Inst *c) {
    char *p = c->line + 1;
    while (*p == ' ') p++;
    while (*p && *p != ' ') p++;
    return p;
}

static char *find_python(const char *resources) {
    const char *env = getenv("WARP_ISPH_FMU_PYTHON");
    if (env && *env) return strdup(env);
    char path[4200];
    snprintf(path, sizeof path, "%s/python.txt", resources);
    FILE *f = fopen(path, "r");
    if (!f) return strdup("python3");
    char buf[4096] = {0};
    if (!fgets(buf, sizeof buf, f)) buf[0] = 0;
    fclose(f);
    buf[strcspn(buf, "\r\n")] = 0;
    return strdup(buf[0] ? buf : "python3");
}

static void uri_path(const char *s, char *out, size_t cap) {   /* %XX-decode a file URI's path */
    size_t k = 0;
    for (size_t i = 0; s[i] && k + 1 < cap; i++) {
        unsigned v;
        if (s[i] == '%' && s[i + 1] && s[i + 2] && sscanf(s + i + 1, "%2X", &v) == 1) { out[k++] = (char)v; i += 2; }
        else out[k++] = s[i];
    }
    out[k] = 0;
}

static const char *resources_path(const char *uri) {
    if (strncmp(uri, "file:///", 8) == 0) return uri + 7;
    if (strncmp(uri, "file:/", 6) == 0) return uri + 5;
    return uri;
}

#endif

/*
 * QEMU TCG plugin: exact instruction counts of one guest function, per call.
 *
 *   qemu-system-arm ... -plugin ./insn-count.so,fn=LO-HI,caller=LO-HI
 *
 * fn: the address range [LO, HI) of the measured function; caller: the range of the one function
 * that calls it (both from `nm -S`, hex). A call starts when the instruction at fn's LO executes
 * and ends at the next instruction executed inside caller's range; every guest instruction in
 * between is counted, callees (libm, kernels) included. Also counted: instructions executed
 * inside fn's own range ("self"). Printed at exit, as `insn-count: ` and one JSON object on a
 * line: {"calls", "min", "max", "mean" (one decimal) per call, "self" (the total),
 * "running_at_exit" (true if a call had not returned)}; tools/qemu/figures.py reads it.
 * With `profile=FILE`, also writes "address count" lines for every instruction executed during
 * the calls (addresses below 1 MiB: the firmware's flash), for a per-function breakdown.
 * Single vCPU, no interrupts in the measured code (the firmware enables none).
 */
#include <inttypes.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qemu-plugin-min.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

static uint64_t fn_lo, fn_hi, caller_lo, caller_hi;
static bool in_call;
static uint64_t current, calls, total, self_total, min_call = UINT64_MAX, max_call;
#define PROFILE_SPAN (1u << 20)
static uint64_t *profile;
static const char *profile_path;

static void on_insn(unsigned int vcpu, void *udata)
{
    uint64_t pc = (uint64_t)(uintptr_t)udata;
    (void)vcpu;
    if (pc >= fn_lo && pc < fn_hi) {
        self_total++;
    }
    if (in_call) {
        if (pc >= caller_lo && pc < caller_hi) {
            in_call = false;
            calls++;
            total += current;
            if (current < min_call) min_call = current;
            if (current > max_call) max_call = current;
        } else {
            current++;
            if (profile && pc < PROFILE_SPAN) profile[pc / 2]++;
            return;
        }
    }
    if (pc == fn_lo) {
        in_call = true;
        current = 1;
        if (profile) profile[pc / 2]++;
    }
}

static void on_tb(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_insn, QEMU_PLUGIN_CB_NO_REGS,
                                               (void *)(uintptr_t)pc);
    }
}

static void on_plugin_exit(qemu_plugin_id_t id, void *udata)
{
    char line[256];
    (void)id;
    (void)udata;
    snprintf(line, sizeof line,
             "insn-count: {\"calls\":%" PRIu64 ",\"min\":%" PRIu64 ",\"mean\":%.1f,"
             "\"max\":%" PRIu64 ",\"self\":%" PRIu64 ",\"running_at_exit\":%s}\n",
             calls, calls ? min_call : 0, calls ? (double)total / (double)calls : 0.0, max_call,
             self_total, in_call ? "true" : "false");
    qemu_plugin_outs(line);
    if (profile) {
        FILE *f = fopen(profile_path, "w");
        if (!f) {
            qemu_plugin_outs("insn-count: cannot write the profile\n");
            return;
        }
        for (uint64_t i = 0; i < PROFILE_SPAN / 2; i++) {
            if (profile[i]) fprintf(f, "%" PRIx64 " %" PRIu64 "\n", i * 2, profile[i]);
        }
        fclose(f);
    }
}

/* "LO-HI" in hex; the Thumb bit of a function symbol is cleared. */
static bool parse_range(const char *s, uint64_t *lo, uint64_t *hi)
{
    char *end;
    *lo = strtoull(s, &end, 16) & ~(uint64_t)1;
    if (*end != '-') return false;
    *hi = strtoull(end + 1, &end, 16);
    return *end == '\0' && *hi > *lo;
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv)
{
    bool have_fn = false, have_caller = false;
    (void)info;
    for (int i = 0; i < argc; i++) {
        if (strncmp(argv[i], "fn=", 3) == 0) {
            have_fn = parse_range(argv[i] + 3, &fn_lo, &fn_hi);
        } else if (strncmp(argv[i], "profile=", 8) == 0) {
            profile_path = argv[i] + 8;
            profile = calloc(PROFILE_SPAN / 2, sizeof *profile);
            if (!profile) return -1;
        } else if (strncmp(argv[i], "caller=", 7) == 0) {
            have_caller = parse_range(argv[i] + 7, &caller_lo, &caller_hi);
        } else {
            fprintf(stderr, "insn-count: unknown argument %s\n", argv[i]);
            return -1;
        }
    }
    if (!have_fn || !have_caller) {
        fprintf(stderr, "insn-count: need fn=LO-HI and caller=LO-HI (hex)\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb);
    qemu_plugin_register_atexit_cb(id, on_plugin_exit, NULL);
    return 0;
}

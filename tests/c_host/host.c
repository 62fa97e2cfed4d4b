/* A minimal C co-simulation host for the native RailTrack FMUs (FMI 2.0 and 3.0): no Python
 * in its process. It dlopens the binary of an extracted FMU and
 *
 *   host 2|3 LIB TOKEN PAD run STEPS.txt OUT.txt   steps "h F" per line -> rail_displacement
 *   host 2|3 LIB TOKEN PAD cycles N                 N instantiate/init/step/free cycles
 *   host 2|3 LIB TOKEN PAD bench N                  N set+doStep+get at h = 1e-5 s: ns/step
 *   host 2|3 LIB TOKEN PAD life                     reset, FMU state get/set/serialise, refusals
 *
 * Exit status 0 on success; the FMU's log messages go to stderr. The FMI 2.0 resource
 * location is $FMU_RESOURCES if set (a PythonFMU slave needs its resources), else a
 * nonexistent one (the native FMUs need none).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi3Functions.h"

#define HOST_NAME "host"
#include "host_common.h"

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category ? category : "", message);
}

/* the calls both versions need, behind one small table */
typedef struct {
    int version;
    void *lib;
    void *c;
    fmi2CallbackFunctions cb;
    fmi2InstantiateTYPE *i2; fmi2FreeInstanceTYPE *free2; fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter2; fmi2ExitInitializationModeTYPE *exit2;
    fmi2SetRealTYPE *setr2; fmi2GetRealTYPE *getr2; fmi2SetStringTYPE *sets2;
    fmi2DoStepTYPE *step2; fmi2ResetTYPE *reset2; fmi2TerminateTYPE *term2;
    fmi2GetFMUstateTYPE *gst2; fmi2SetFMUstateTYPE *sst2; fmi2FreeFMUstateTYPE *fst2;
    fmi2SerializedFMUstateSizeTYPE *ssz2; fmi2SerializeFMUstateTYPE *ser2;
    fmi2DeSerializeFMUstateTYPE *des2;
    fmi3InstantiateCoSimulationTYPE *i3; fmi3FreeInstanceTYPE *free3;
    fmi3EnterInitializationModeTYPE *enter3; fmi3ExitInitializationModeTYPE *exit3;
    fmi3SetFloat64TYPE *setr3; fmi3GetFloat64TYPE *getr3; fmi3SetStringTYPE *sets3;
    fmi3DoStepTYPE *step3; fmi3TerminateTYPE *term3; fmi3ResetTYPE *reset3;
    fmi3GetFMUStateTYPE *gst3; fmi3SetFMUStateTYPE *sst3; fmi3FreeFMUStateTYPE *fst3;
    fmi3SerializedFMUStateSizeTYPE *ssz3; fmi3SerializeFMUStateTYPE *ser3;
    fmi3DeserializeFMUStateTYPE *des3;
} fmu;

static void load(fmu *f, int version, const char *path)
{
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib)
        FAIL("dlopen %s: %s", path, dlerror());
    memset(f, 0, sizeof *f);
    f->lib = lib;
    f->version = version;
    if (version == 2) {
        f->i2 = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
        f->free2 = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");
        f->setup2 = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
        f->enter2 = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
        f->exit2 = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
        f->setr2 = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
        f->getr2 = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
        f->sets2 = (fmi2SetStringTYPE *)sym(lib, "fmi2SetString");
        f->step2 = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
        f->reset2 = (fmi2ResetTYPE *)sym(lib, "fmi2Reset");
        f->term2 = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
        f->gst2 = (fmi2GetFMUstateTYPE *)sym(lib, "fmi2GetFMUstate");
        f->sst2 = (fmi2SetFMUstateTYPE *)sym(lib, "fmi2SetFMUstate");
        f->fst2 = (fmi2FreeFMUstateTYPE *)sym(lib, "fmi2FreeFMUstate");
        f->ssz2 = (fmi2SerializedFMUstateSizeTYPE *)sym(lib, "fmi2SerializedFMUstateSize");
        f->ser2 = (fmi2SerializeFMUstateTYPE *)sym(lib, "fmi2SerializeFMUstate");
        f->des2 = (fmi2DeSerializeFMUstateTYPE *)sym(lib, "fmi2DeSerializeFMUstate");
        f->cb.logger = logger2;
        f->cb.allocateMemory = calloc;
        f->cb.freeMemory = free;
    } else {
        f->i3 = (fmi3InstantiateCoSimulationTYPE *)sym(lib, "fmi3InstantiateCoSimulation");
        f->free3 = (fmi3FreeInstanceTYPE *)sym(lib, "fmi3FreeInstance");
        f->enter3 = (fmi3EnterInitializationModeTYPE *)sym(lib, "fmi3EnterInitializationMode");
        f->exit3 = (fmi3ExitInitializationModeTYPE *)sym(lib, "fmi3ExitInitializationMode");
        f->setr3 = (fmi3SetFloat64TYPE *)sym(lib, "fmi3SetFloat64");
        f->getr3 = (fmi3GetFloat64TYPE *)sym(lib, "fmi3GetFloat64");
        f->sets3 = (fmi3SetStringTYPE *)sym(lib, "fmi3SetString");
        f->step3 = (fmi3DoStepTYPE *)sym(lib, "fmi3DoStep");
        f->term3 = (fmi3TerminateTYPE *)sym(lib, "fmi3Terminate");
        f->reset3 = (fmi3ResetTYPE *)sym(lib, "fmi3Reset");
        f->gst3 = (fmi3GetFMUStateTYPE *)sym(lib, "fmi3GetFMUState");
        f->sst3 = (fmi3SetFMUStateTYPE *)sym(lib, "fmi3SetFMUState");
        f->fst3 = (fmi3FreeFMUStateTYPE *)sym(lib, "fmi3FreeFMUState");
        f->ssz3 = (fmi3SerializedFMUStateSizeTYPE *)sym(lib, "fmi3SerializedFMUStateSize");
        f->ser3 = (fmi3SerializeFMUStateTYPE *)sym(lib, "fmi3SerializeFMUState");
        f->des3 = (fmi3DeserializeFMUStateTYPE *)sym(lib, "fmi3DeserializeFMUState");
    }
}

/* PAD is a pad name or NAME@STATIC_LOAD@LOAD_FILTER_FREQUENCY[@ITS_VR] (vr 4, and 13 unless
 * given: a multi-port FMU's load_filter_frequency sits after its states) */
static void start(fmu *f, const char *token, const char *spec)
{
    const fmi2ValueReference vr_pad = 3;
    fmi2ValueReference vr_par[2] = {4, 13};
    char name[64];
    const char *pad = name, *at = strchr(spec, '@');
    double par[2] = {0.0, 0.0};
    int npar = 0;
    strncpy(name, spec, sizeof name - 1);
    name[sizeof name - 1] = '\0';
    if (at) {
        unsigned vr;
        const int n = sscanf(at, "@%lf@%lf@%u", &par[0], &par[1], &vr);
        name[at - spec < (long)sizeof name ? at - spec : (long)sizeof name - 1] = '\0';
        if (n < 2) FAIL("bad pad spec %s", spec);
        if (n == 3)
            vr_par[1] = (fmi2ValueReference)vr;
        npar = 2;
    }
    if (f->version == 2) {
        const char *resources = getenv("FMU_RESOURCES");
        f->c = f->i2("host", fmi2CoSimulation, token, resources ? resources : "file:///nonexistent",
                     &f->cb, fmi2False, fmi2False);
        if (!f->c) FAIL("fmi2Instantiate failed");
        if (f->setup2(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) FAIL("setup");
        if (f->sets2(f->c, &vr_pad, 1, &pad) != fmi2OK) FAIL("set pad");
        if (npar && f->setr2(f->c, vr_par, 2, par) != fmi2OK) FAIL("set parameters");
        if (f->enter2(f->c) != fmi2OK) FAIL("enter");
        if (f->exit2(f->c) != fmi2OK) FAIL("exit");
    } else {
        f->c = f->i3("host", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                     NULL, logger3, NULL);
        if (!f->c) FAIL("fmi3InstantiateCoSimulation failed");
        if (f->sets3(f->c, &vr_pad, 1, &pad, 1) != fmi3OK) FAIL("set pad");
        if (npar && f->setr3(f->c, vr_par, 2, par, 2) != fmi3OK) FAIL("set parameters");
        if (f->enter3(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK) FAIL("enter");
        if (f->exit3(f->c) != fmi3OK) FAIL("exit");
    }
}

static int step(fmu *f, double t, double h, double force, double *w)
{
    const unsigned vr_f = 0, vr_w = 1;
    if (f->version == 2) {
        if (f->setr2(f->c, &vr_f, 1, &force) != fmi2OK) return 1;
        if (f->step2(f->c, t, h, fmi2True) != fmi2OK) return 1;
        return f->getr2(f->c, &vr_w, 1, w) != fmi2OK;
    } else {
        fmi3Boolean ev, term, early;
        fmi3Float64 last;
        if (f->setr3(f->c, &vr_f, 1, &force, 1) != fmi3OK) return 1;
        if (f->step3(f->c, t, h, fmi3True, &ev, &term, &early, &last) != fmi3OK) return 1;
        return f->getr3(f->c, &vr_w, 1, w, 1) != fmi3OK;
    }
}

static void stop(fmu *f)
{
    if (f->version == 2) {
        f->term2(f->c);
        f->free2(f->c);
    } else {
        f->term3(f->c);
        f->free3(f->c);
    }
    f->c = NULL;
}

static int run(fmu *f, const char *token, const char *pad, const char *in, const char *out)
{
    FILE *fi = fopen(in, "r"), *fo = fopen(out, "w");
    double h, force, w, t = 0.0;
    if (!fi || !fo) FAIL("cannot open %s or %s", in, out);
    start(f, token, pad);
    while (fscanf(fi, "%lf %lf", &h, &force) == 2) {
        if (step(f, t, h, force, &w)) FAIL("step at t = %.17g failed", t);
        t += h;
        fprintf(fo, "%.17g\n", w);
    }
    stop(f);
    fclose(fi);
    fclose(fo);
    return 0;
}

static int cycles(fmu *f, const char *token, const char *pad, long n)
{
    double w;
    for (long k = 0; k < n; k++) {
        start(f, token, pad);
        for (int i = 0; i < 10; i++)
            if (step(f, i * 1e-4, 1e-4, 1.0e5 + 1e3 * i, &w)) FAIL("cycle %ld step failed", k);
        stop(f);
    }
    printf("%ld cycles\n", n);
    return 0;
}

static int bench(fmu *f, const char *token, const char *pad, long n)
{
    struct timespec a, b;
    double w, sum = 0.0, t = 0.0;
    start(f, token, pad);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < n; k++) {
        if (step(f, t, 1e-5, 1.0e5 + 1e3 * (double)(k % 100) * 0.01, &w)) FAIL("bench step");
        t += 1e-5;
        sum += w;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    stop(f);
    printf("%.3f ns/step (checksum %.6g)\n",
           ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n, sum);
    return 0;
}

/* FMI 3.0 life cycle for valgrind: reset, state get/set/serialise, refused calls */
static int life3(fmu *f, const char *token, const char *pad)
{
    fmi3FMUState s = NULL, s2 = NULL;
    size_t size;
    fmi3Byte *bytes;
    double w1, w2, t = 0.0, bad = 1.0 / 0.0;
    const fmi3ValueReference vr_f = 0, vr_bad = 999999, vr_pad = 3;  /* bad: beyond any build's */
    const char *hard = "hard";
    fmi3Boolean ev, term, early;
    fmi3Float64 last;
    start(f, token, pad);
    for (int i = 0; i < 100; i++, t += 1e-5)
        if (step(f, t, 1e-5, 1.1e5, &w1)) FAIL("step");
    if (f->gst3(f->c, &s) != fmi3OK) FAIL("get state");
    if (f->ssz3(f->c, s, &size) != fmi3OK) FAIL("state size");
    bytes = (fmi3Byte *)malloc(size);
    if (f->ser3(f->c, s, bytes, size) != fmi3OK) FAIL("serialise");
    if (f->des3(f->c, bytes, size, &s2) != fmi3OK) FAIL("deserialise");
    free(bytes);
    if (step(f, t, 1e-5, 0.9e5, &w1)) FAIL("step");
    if (f->sst3(f->c, s2) != fmi3OK) FAIL("set state");
    if (step(f, t, 1e-5, 0.9e5, &w2)) FAIL("step");
    if (w1 != w2) FAIL("state did not come back: %.17g != %.17g", w1, w2);
    f->fst3(f->c, &s);
    f->fst3(f->c, &s2);
    if (f->getr3(f->c, &vr_bad, 1, &w1, 1) != fmi3Error) FAIL("bad vr accepted");
    if (f->sets3(f->c, &vr_pad, 1, &hard, 1) != fmi3Error) FAIL("pad accepted after init");
    if (f->setr3(f->c, &vr_f, 1, &bad, 1) != fmi3OK) FAIL("set force");
    if (f->step3(f->c, t + 1e-5, 1e-5, fmi3True, &ev, &term, &early, &last) != fmi3Discard)
        FAIL("bad step accepted");
    if (step(f, t + 1e-5, 1e-5, 1.0e5, &w1)) FAIL("step after refusals");
    if (f->reset3(f->c) != fmi3OK) FAIL("reset");
    stop(f);
    printf("life ok\n");
    return 0;
}

/* FMI 2.0 life cycle for valgrind: reset, state get/set/serialise, refused calls */
static int life(fmu *f, const char *token, const char *pad)
{
    fmi2FMUstate s = NULL, s2 = NULL;
    size_t size;
    fmi2Byte *bytes;
    double w1, w2, t = 0.0, bad = 1.0 / 0.0;
    const fmi2ValueReference vr_f = 0, vr_bad = 999999, vr_pad = 3;  /* bad: beyond any build's */
    const char *hard = "hard";
    start(f, token, pad);
    for (int i = 0; i < 100; i++, t += 1e-5)
        if (step(f, t, 1e-5, 1.1e5, &w1)) FAIL("step");
    if (f->gst2(f->c, &s) != fmi2OK) FAIL("get state");
    if (f->ssz2(f->c, s, &size) != fmi2OK) FAIL("state size");
    bytes = (fmi2Byte *)malloc(size);
    if (f->ser2(f->c, s, bytes, size) != fmi2OK) FAIL("serialise");
    if (f->des2(f->c, bytes, size, &s2) != fmi2OK) FAIL("deserialise");
    free(bytes);
    if (step(f, t, 1e-5, 0.9e5, &w1)) FAIL("step");
    if (f->sst2(f->c, s2) != fmi2OK) FAIL("set state");
    if (step(f, t, 1e-5, 0.9e5, &w2)) FAIL("step");
    if (w1 != w2) FAIL("state did not come back: %.17g != %.17g", w1, w2);
    f->fst2(f->c, &s);
    f->fst2(f->c, &s2);
    /* refusals: never fatal, the instance stays usable */
    if (f->getr2(f->c, &vr_bad, 1, &w1) != fmi2Error) FAIL("bad vr accepted");
    if (f->getr2(f->c, &vr_bad, 1, &w1) != fmi2Error) FAIL("bad vr accepted");
    if (f->sets2(f->c, &vr_pad, 1, &hard) != fmi2Error) FAIL("pad accepted after init");
    if (f->setr2(f->c, &vr_f, 1, &bad) != fmi2OK) FAIL("set force");
    if (f->step2(f->c, t + 1e-5, 1e-5, fmi2True) != fmi2Discard) FAIL("bad step accepted");
    if (f->step2(f->c, t + 1e-5, 0.0, fmi2True) != fmi2Discard) FAIL("bad step accepted");
    if (step(f, t + 1e-5, 1e-5, 1.0e5, &w1)) FAIL("step after refusals");
    if (f->reset2(f->c) != fmi2OK) FAIL("reset");
    stop(f);
    printf("life ok\n");
    return 0;
}

int main(int argc, char **argv)
{
    fmu f;
    int status;
    if (argc < 6)
        FAIL("usage: host 2|3 LIB TOKEN PAD run|cycles|bench|life ...");
    load(&f, atoi(argv[1]), argv[2]);
    if (!strcmp(argv[5], "run") && argc == 8)
        status = run(&f, argv[3], argv[4], argv[6], argv[7]);
    else if (!strcmp(argv[5], "cycles") && argc == 7)
        status = cycles(&f, argv[3], argv[4], atol(argv[6]));
    else if (!strcmp(argv[5], "bench") && argc == 7)
        status = bench(&f, argv[3], argv[4], atol(argv[6]));
    else if (!strcmp(argv[5], "life"))
        status = f.version == 2 ? life(&f, argv[3], argv[4]) : life3(&f, argv[3], argv[4]);
    else
        FAIL("unknown command %s", argv[5]);
    if (dlclose(f.lib) != 0)   /* unload: the FMU leaves nothing behind that needs it */
        FAIL("dlclose: %s", dlerror());
    return status;
}

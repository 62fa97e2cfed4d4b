/* A minimal C model-exchange host for the native RailTrack FMU (FMI 2.0), no Python in its
 * process: it dlopens the binary, runs the load-scheduled model (load_filter_frequency =
 * 2 Hz) through N explicit Euler steps of H s under a falling contact force, reading the
 * states, derivatives, outputs and the state variables by value reference, and frees it.
 *
 *   me_host LIB TOKEN NX N H     NX states; prints "me ok <rail_displacement>"
 *
 * For valgrind (tests/test_native_load.py); exit status 0 on success.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#define HOST_NAME "me_host"
#include "host_common.h"

int main(int argc, char **argv)
{
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    const fmi2ValueReference vr_f = 0, vr_w = 1, vr_load = 4, vr_filter = 13, vr_pad = 3;
    const fmi2String medium = "medium";
    fmi2Real w = 0.0, load = 1e5, two = 2.0;
    double *x, *dx, *nom, h;
    long n_steps;
    size_t nx;
    if (argc != 6)
        FAIL("usage: me_host LIB TOKEN NX N H");
    nx = (size_t)atol(argv[3]);
    n_steps = atol(argv[4]);
    h = atof(argv[5]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib)
        FAIL("dlopen: %s", dlerror());
    {
        fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
        fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *exitm = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
        fmi2EnterContinuousTimeModeTYPE *ct = (fmi2EnterContinuousTimeModeTYPE *)sym(lib, "fmi2EnterContinuousTimeMode");
        fmi2SetRealTYPE *setr = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
        fmi2GetRealTYPE *getr = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
        fmi2SetStringTYPE *sets = (fmi2SetStringTYPE *)sym(lib, "fmi2SetString");
        fmi2SetTimeTYPE *sett = (fmi2SetTimeTYPE *)sym(lib, "fmi2SetTime");
        fmi2SetContinuousStatesTYPE *setx = (fmi2SetContinuousStatesTYPE *)sym(lib, "fmi2SetContinuousStates");
        fmi2GetContinuousStatesTYPE *getx = (fmi2GetContinuousStatesTYPE *)sym(lib, "fmi2GetContinuousStates");
        fmi2GetDerivativesTYPE *getdx = (fmi2GetDerivativesTYPE *)sym(lib, "fmi2GetDerivatives");
        fmi2GetNominalsOfContinuousStatesTYPE *getn = (fmi2GetNominalsOfContinuousStatesTYPE *)sym(lib, "fmi2GetNominalsOfContinuousStates");
        fmi2TerminateTYPE *term = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
        fmi2FreeInstanceTYPE *freei = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");
        c = inst("me", fmi2ModelExchange, argv[2], "file:///nonexistent", &cb, fmi2False, fmi2True);
        if (!c)
            FAIL("instantiate");
        if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) FAIL("setup");
        if (sets(c, &vr_pad, 1, &medium) != fmi2OK) FAIL("pad");
        if (setr(c, &vr_load, 1, &load) != fmi2OK || setr(c, &vr_filter, 1, &two) != fmi2OK)
            FAIL("parameters");
        if (enter(c) != fmi2OK || exitm(c) != fmi2OK || ct(c) != fmi2OK) FAIL("initialise");
        x = (double *)malloc(nx * sizeof *x);
        dx = (double *)malloc(nx * sizeof *dx);
        nom = (double *)malloc(nx * sizeof *nom);
        if (getn(c, nom, nx) != fmi2OK) FAIL("nominals");
        for (long k = 0; k < n_steps; k++) {
            const fmi2Real t = (double)k * h, F = 1e5 - 1e7 * t;
            fmi2ValueReference vr_state = 15 + (fmi2ValueReference)(k % 64);
            fmi2Real sv;
            if (sett(c, t) != fmi2OK || setr(c, &vr_f, 1, &F) != fmi2OK) FAIL("input");
            if (getx(c, x, nx) != fmi2OK || getdx(c, dx, nx) != fmi2OK) FAIL("derivatives");
            for (size_t i = 0; i < nx; i++)
                x[i] += h * dx[i];
            if (setx(c, x, nx) != fmi2OK) FAIL("states");
            if (getr(c, &vr_w, 1, &w) != fmi2OK || getr(c, &vr_state, 1, &sv) != fmi2OK)
                FAIL("outputs");
        }
        if (term(c) != fmi2OK) FAIL("terminate");
        freei(c);
    }
    free(x);
    free(dx);
    free(nom);
    dlclose(lib);
    printf("me ok %.17g\n", w);
    return 0;
}

/* What the C hosts (host.c, me_host.c) share: the failure exit, symbol lookup and the FMI 2.0
 * logger. Define HOST_NAME (the prefix of failure messages) before including it. */
#ifndef RAILTRACK_HOST_COMMON_H
#define RAILTRACK_HOST_COMMON_H

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#define FAIL(...) do { fprintf(stderr, HOST_NAME ": " __VA_ARGS__); fputc('\n', stderr); exit(1); } while (0)

static void *sym(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (!p)
        FAIL("missing symbol %s", name);
    return p;
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category ? category : "");
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

#endif

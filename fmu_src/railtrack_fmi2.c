/* RailTrack native FMU: FMI 2.0 interface (co-simulation and model exchange in one binary).
 *
 * Co-simulation: exact response to the force over a step given as a Taylor cubic
 * (contact_force and its rates, set either as the inputs 10-12 or through
 * fmi2SetRealInputDerivatives on contact_force, orders 1-3: the same storage). Model
 * exchange: x' = A x + B dF; the rate inputs are ignored there (the host integrates).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "railtrack_model.h"


typedef struct {
    rt_instance m;
    fmi2CallbackFunctions cb;
    fmi2Type type;
    int logging;
    char name[128];
} component;

static void log_cb(void *ctx, int status, const char *category, const char *message)
{
    component *c = (component *)ctx;
    if (!c->cb.logger)
        return;
    if (!c->logging && status == RT_OK)
        return;
    /* the message goes through "%s": a '%' in it is never a format */
    c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)status, category, "%s",
                 message);
}

static fmi2Status st(int s)
{
    return (fmi2Status)s;
}

#define COMPONENT(fn)                                                                      \
    component *c = (component *)comp;                                                      \
    if (!c)                                                                                \
        return fmi2Error;

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    component *c;
    (void)fmuResourceLocation;   /* the fits are compiled in: no resources are read */
    (void)visible;
    if (!functions)
        return NULL;
    if (!fmuGUID || strcmp(fmuGUID, RT_GUID_FMI2) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              "GUID %s does not match this binary (%s): the model description "
                              "and the binary come from different builds",
                              fmuGUID ? fmuGUID : "(null)", RT_GUID_FMI2);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)
        return NULL;
    if (functions->allocateMemory)
        c = (component *)functions->allocateMemory(1, sizeof *c);
    else
        c = (component *)calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->cb = *functions;
    c->type = fmuType;
    c->logging = loggingOn ? 1 : 0;
    strncpy(c->name, instanceName ? instanceName : "", sizeof c->name - 1);
    c->name[sizeof c->name - 1] = '\0';
    rt_init(&c->m, log_cb, c, c->type == fmi2ModelExchange);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    component *c = (component *)comp;
    if (!c)
        return;
    if (c->cb.freeMemory)
        c->cb.freeMemory(c);
    else
        free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    COMPONENT(SetDebugLogging)
    (void)nCategories;
    (void)categories;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    COMPONENT(SetupExperiment)
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!isfinite(startTime)) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "startTime must be finite, got %g",
               startTime);
        return fmi2Error;
    }
    c->m.d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    COMPONENT(EnterInitializationMode)
    c->m.d.phase = RT_INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    COMPONENT(ExitInitializationMode)
    if (rt_select(&c->m) != RT_OK)
        return fmi2Error;   /* reason logged; the instance stays in initialisation mode */
    c->m.d.phase = RT_RUNNING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    COMPONENT(Terminate)
    c->m.d.phase = RT_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    COMPONENT(Reset)
    rt_init(&c->m, log_cb, c, c->type == fmi2ModelExchange);
    return fmi2OK;
}

/* ---- get / set ------------------------------------------------------------------------ */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    COMPONENT(GetReal)
    if (nvr && (!vr || !value))
        return fmi2Error;
    if (c->type == fmi2ModelExchange && c->m.d.phase >= RT_RUNNING)
        rt_me_outputs(&c->m);
    for (size_t i = 0; i < nvr; i++)
        if (rt_get_real(&c->m, vr[i], &value[i]) != RT_OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    COMPONENT(GetInteger)
    if (nvr && (!vr || !value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        int v;
        if (rt_get_integer(&c->m, vr[i], &v) != RT_OK)
            return fmi2Error;
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    COMPONENT(GetBoolean)
    (void)value;
    if (nvr == 0)
        return fmi2OK;
    rt_log(&c->m, RT_ERROR, "logStatusError", "unknown Boolean value reference %u",
           vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    COMPONENT(GetString)
    if (nvr && (!vr || !value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (rt_get_string(&c->m, vr[i], &value[i]) != RT_OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    COMPONENT(SetReal)
    if (nvr && (!vr || !value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (rt_set_real(&c->m, vr[i], value[i]) != RT_OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    COMPONENT(SetInteger)
    (void)value;
    if (nvr == 0)
        return fmi2OK;
    rt_log(&c->m, RT_ERROR, "logStatusError",
           "value reference %u is not a settable Integer (fit_order is calculated)",
           vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    COMPONENT(SetBoolean)
    (void)value;
    if (nvr == 0)
        return fmi2OK;
    rt_log(&c->m, RT_ERROR, "logStatusError", "unknown Boolean value reference %u",
           vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    COMPONENT(SetString)
    if (nvr && (!vr || !value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (rt_set_string(&c->m, vr[i], value[i]) != RT_OK)
            return fmi2Error;
    return fmi2OK;
}

/* ---- FMU state ------------------------------------------------------------------------ */

static void *mem_alloc(component *c, size_t size)
{
    return c->cb.allocateMemory ? c->cb.allocateMemory(1, size) : calloc(1, size);
}

static void mem_free(component *c, void *p)
{
    if (c->cb.freeMemory)
        c->cb.freeMemory(p);
    else
        free(p);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    COMPONENT(GetFMUstate)
    if (!state)
        return fmi2Error;
    if (!*state) {
        *state = mem_alloc(c, sizeof(rt_data));
        if (!*state) {
            rt_log(&c->m, RT_ERROR, "logStatusError", "out of memory for an FMU state");
            return fmi2Error;
        }
    }
    memcpy(*state, &c->m.d, sizeof(rt_data));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    COMPONENT(SetFMUstate)
    if (!state) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SetFMUstate: NULL state");
        return fmi2Error;
    }
    return st(rt_set_state_data(&c->m, (const rt_data *)state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    COMPONENT(FreeFMUstate)
    if (state && *state) {
        mem_free(c, *state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    COMPONENT(SerializedFMUstateSize)
    (void)state;
    if (!size)
        return fmi2Error;
    *size = rt_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    COMPONENT(SerializeFMUstate)
    if (!state || !bytes || rt_serialize((const rt_data *)state, (unsigned char *)bytes, size)) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SerializeFMUstate: need %u bytes",
               (unsigned)rt_serialized_size());
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *state)
{
    rt_data d;
    COMPONENT(DeSerializeFMUstate)
    if (!state || !serializedState
        || rt_deserialize(&d, (const unsigned char *)serializedState, size)) {
        rt_log(&c->m, RT_ERROR, "logStatusError",
               "DeSerializeFMUstate: not a RailTrack state of this build");
        return fmi2Error;
    }
    if (!*state) {
        *state = mem_alloc(c, sizeof(rt_data));
        if (!*state)
            return fmi2Error;
    }
    memcpy(*state, &d, sizeof d);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                        const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    COMPONENT(GetDirectionalDerivative)
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    rt_log(&c->m, RT_ERROR, "logStatusError", "directional derivatives are not provided");
    return fmi2Error;
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    COMPONENT(SetRealInputDerivatives)
    if (nvr && (!vr || !order || !value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        int port;
        if (rt_port_vr(vr[i], &port) != RT_P_FORCE || order[i] < 1 || order[i] > 3) {
            rt_log(&c->m, RT_ERROR, "logStatusError",
                   "input derivative (value reference %u, order %d) not accepted: only "
                   "contact_force (0), orders 1 to 3", vr[i], (int)order[i]);
            return fmi2Error;
        }
        c->m.d.u[order[i]][port] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    COMPONENT(GetRealOutputDerivatives)
    (void)vr; (void)nvr; (void)order; (void)value;
    rt_log(&c->m, RT_ERROR, "logStatusError", "output derivatives are not provided");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    COMPONENT(DoStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    return st(rt_do_step(&c->m, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    COMPONENT(CancelStep)
    rt_log(&c->m, RT_ERROR, "logStatusError", "doStep never runs asynchronously");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    COMPONENT(GetStatus)
    if (s == fmi2DoStepStatus && value) {
        *value = fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    COMPONENT(GetRealStatus)
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->m.d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    COMPONENT(GetIntegerStatus)
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    COMPONENT(GetBooleanStatus)
    if (s == fmi2Terminated && value) {
        *value = fmi2False;   /* a refused step never ends the simulation on its own */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    COMPONENT(GetStringStatus)
    (void)s; (void)value;
    return fmi2Discard;
}

/* ---- model exchange ------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    COMPONENT(EnterEventMode)
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    COMPONENT(NewDiscreteStates)
    if (!info)
        return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    COMPONENT(EnterContinuousTimeMode)
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    COMPONENT(CompletedIntegratorStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode)
        *enterEventMode = fmi2False;
    if (terminateSimulation)
        *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    COMPONENT(SetTime)
    c->m.d.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    COMPONENT(SetContinuousStates)
    if (nx != RT_NX || !x) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SetContinuousStates: expected %d states",
               RT_NX);
        return fmi2Error;
    }
    rt_set_states(&c->m, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    COMPONENT(GetDerivatives)
    if (nx != RT_NX || !derivatives) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "GetDerivatives: expected %d states", RT_NX);
        return fmi2Error;
    }
    rt_derivatives(&c->m, derivatives);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    COMPONENT(GetEventIndicators)
    (void)eventIndicators;
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    COMPONENT(GetContinuousStates)
    if (nx != RT_NX || !x)
        return fmi2Error;
    rt_get_states(&c->m, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx)
{
    COMPONENT(GetNominalsOfContinuousStates)
    if (nx != RT_NX || !x_nominal)
        return fmi2Error;
    rt_state_nominals(&c->m, x_nominal);
    return fmi2OK;
}

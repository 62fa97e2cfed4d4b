/* RailTrack native FMU: FMI 3.0 interface (co-simulation and model exchange in one binary).
 *
 * FMI 3.0 has no fmi3SetInputDerivatives: the rates of contact_force are the input variables
 * contact_force_rate, _rate2, _rate3 (value references 10-12), declared with the `derivative`
 * attribute (10 is the derivative of 0, 11 of 10, 12 of 11). Co-simulation steps are exact for
 * the force cubic they define; model exchange ignores them. No event mode, no clocks.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "railtrack_model.h"

typedef struct {
    rt_instance m;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int me;
    int logging;
} component;

static void log_cb(void *ctx, int status, const char *category, const char *message)
{
    component *c = (component *)ctx;
    if (!c->logger || (!c->logging && status == RT_OK))
        return;
    c->logger(c->env, (fmi3Status)status, category, message);
}

#define COMPONENT()                                                                        \
    component *c = (component *)instance;                                                  \
    if (!c)                                                                                \
        return fmi3Error;

static fmi3Status unsupported(fmi3Instance instance, const char *what)
{
    COMPONENT()
    rt_log(&c->m, RT_ERROR, "logStatusError", "%s is not supported by this FMU", what);
    return fmi3Error;
}

static fmi3Status no_such_vr(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                             const char *type)
{
    COMPONENT()
    if (nvr == 0)
        return fmi3OK;
    rt_log(&c->m, RT_ERROR, "logStatusError", "unknown %s value reference %u", type,
           vr ? vr[0] : 0u);
    return fmi3Error;
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

static component *instantiate(fmi3String instanceName, fmi3String token,
                              fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                              fmi3LogMessageCallback logger, int me)
{
    component *c;
    (void)instanceName;
    if (!token || strcmp(token, RT_GUID_FMI3) != 0) {
        if (logger)
            logger(env, fmi3Error, "logStatusError",
                   "instantiationToken does not match this binary: the model description "
                   "and the binary come from different builds");
        return NULL;
    }
    c = (component *)calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->env = env;
    c->logger = logger;
    c->me = me;
    c->logging = loggingOn ? 1 : 0;
    rt_init(&c->m, log_cb, c, c->me);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath;   /* the fits are compiled in: no resources are read */
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName,
                                         fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "event mode is not supported (hasEventMode=false)");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    COMPONENT()
    (void)nCategories; (void)categories;
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    COMPONENT()
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!isfinite(startTime)) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "startTime must be finite, got %g",
               startTime);
        return fmi3Error;
    }
    c->m.d.time = startTime;
    c->m.d.phase = RT_INIT_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    COMPONENT()
    if (rt_select(&c->m) != RT_OK)
        return fmi3Error;   /* reason logged; the instance stays in initialisation mode */
    c->m.d.phase = RT_RUNNING;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    COMPONENT()
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    COMPONENT()
    c->m.d.phase = RT_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    COMPONENT()
    rt_init(&c->m, log_cb, c, c->me);
    return fmi3OK;
}

/* ---- get / set ------------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    COMPONENT()
    if (nvr != nValues || (nvr && (!vr || !values)))
        return fmi3Error;
    if (c->me && c->m.d.phase >= RT_RUNNING)
        rt_me_outputs(&c->m);
    for (size_t i = 0; i < nvr; i++)
        if (rt_get_real(&c->m, vr[i], &values[i]) != RT_OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    COMPONENT()
    if (nvr != nValues || (nvr && (!vr || !values)))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == RT_VR_TIME) {
            rt_log(&c->m, RT_ERROR, "logStatusError", "time is the independent variable");
            return fmi3Error;
        }
        if (rt_set_real(&c->m, vr[i], values[i]) != RT_OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    COMPONENT()
    if (nvr != nValues || (nvr && (!vr || !values)))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        int v;
        if (rt_get_integer(&c->m, vr[i], &v) != RT_OK)
            return fmi3Error;
        values[i] = v;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    COMPONENT()
    if (nvr != nValues || (nvr && (!vr || !values)))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (rt_get_string(&c->m, vr[i], &values[i]) != RT_OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    COMPONENT()
    if (nvr != nValues || (nvr && (!vr || !values)))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (rt_set_string(&c->m, vr[i], values[i]) != RT_OK)
            return fmi3Error;
    return fmi3OK;
}

#define NO_GET(Name, T, type)                                                              \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[],        \
                             size_t nvr, T values[], size_t nValues)                       \
    {                                                                                      \
        (void)values; (void)nValues;                                                       \
        return no_such_vr(instance, vr, nvr, type);                                        \
    }
#define NO_SET(Name, T, type)                                                              \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[],        \
                             size_t nvr, const T values[], size_t nValues)                 \
    {                                                                                      \
        (void)values; (void)nValues;                                                       \
        return no_such_vr(instance, vr, nvr, type);                                        \
    }

NO_GET(Float32, fmi3Float32, "Float32")
NO_GET(Int8, fmi3Int8, "Int8")
NO_GET(UInt8, fmi3UInt8, "UInt8")
NO_GET(Int16, fmi3Int16, "Int16")
NO_GET(UInt16, fmi3UInt16, "UInt16")
NO_GET(UInt32, fmi3UInt32, "UInt32")
NO_GET(Int64, fmi3Int64, "Int64")
NO_GET(UInt64, fmi3UInt64, "UInt64")
NO_GET(Boolean, fmi3Boolean, "Boolean")
NO_SET(Float32, fmi3Float32, "Float32")
NO_SET(Int8, fmi3Int8, "Int8")
NO_SET(UInt8, fmi3UInt8, "UInt8")
NO_SET(Int16, fmi3Int16, "Int16")
NO_SET(UInt16, fmi3UInt16, "UInt16")
NO_SET(Int32, fmi3Int32, "settable Int32 (fit_order is calculated)")
NO_SET(UInt32, fmi3UInt32, "UInt32")
NO_SET(Int64, fmi3Int64, "Int64")
NO_SET(UInt64, fmi3UInt64, "UInt64")
NO_SET(Boolean, fmi3Boolean, "Boolean")

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_vr(instance, vr, nvr, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_vr(instance, vr, nvr, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

/* ---- FMU state ------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    COMPONENT()
    if (!state)
        return fmi3Error;
    if (!*state) {
        *state = calloc(1, sizeof(rt_data));
        if (!*state) {
            rt_log(&c->m, RT_ERROR, "logStatusError", "out of memory for an FMU state");
            return fmi3Error;
        }
    }
    memcpy(*state, &c->m.d, sizeof(rt_data));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state)
{
    COMPONENT()
    if (!state) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SetFMUState: NULL state");
        return fmi3Error;
    }
    return (fmi3Status)rt_set_state_data(&c->m, (const rt_data *)state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    COMPONENT()
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size)
{
    COMPONENT()
    (void)state;
    if (!size)
        return fmi3Error;
    *size = rt_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                 fmi3Byte serializedState[], size_t size)
{
    COMPONENT()
    if (!state || !serializedState
        || rt_serialize((const rt_data *)state, (unsigned char *)serializedState, size)) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SerializeFMUState: need %u bytes",
               (unsigned)rt_serialized_size());
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *state)
{
    rt_data d;
    COMPONENT()
    if (!state || !serializedState
        || rt_deserialize(&d, (const unsigned char *)serializedState, size)) {
        rt_log(&c->m, RT_ERROR, "logStatusError",
               "DeserializeFMUState: not a RailTrack state of this build");
        return fmi3Error;
    }
    if (!*state) {
        *state = calloc(1, sizeof(rt_data));
        if (!*state)
            return fmi3Error;
    }
    memcpy(*state, &d, sizeof d);
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "configuration mode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "configuration mode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)intervals; (void)qualifiers;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)counters; (void)resolutions; (void)qualifiers;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, fmi3Float64 shifts[])
{
    (void)shifts;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)counters; (void)resolutions;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)intervals;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)counters; (void)resolutions;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, const fmi3Float64 shifts[])
{
    (void)shifts;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)counters; (void)resolutions;
    return no_such_vr(instance, vr, nvr, "Clock");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    COMPONENT()
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    COMPONENT()
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- model exchange ------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    COMPONENT()
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    COMPONENT()
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    COMPONENT()
    c->m.d.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx)
{
    COMPONENT()
    if (nx != RT_NX || !x) {
        rt_log(&c->m, RT_ERROR, "logStatusError", "SetContinuousStates: expected %d states",
               RT_NX);
        return fmi3Error;
    }
    rt_set_states(&c->m, x);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nx)
{
    COMPONENT()
    if (nx != RT_NX || !derivatives)
        return fmi3Error;
    rt_derivatives(&c->m, derivatives);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    COMPONENT()
    (void)eventIndicators;
    return nEventIndicators == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx)
{
    COMPONENT()
    if (nx != RT_NX || !x)
        return fmi3Error;
    rt_get_states(&c->m, x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nx)
{
    COMPONENT()
    if (nx != RT_NX || !nominals)
        return fmi3Error;
    rt_state_nominals(&c->m, nominals);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    COMPONENT()
    if (nEventIndicators) *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    COMPONENT()
    if (nContinuousStates) *nContinuousStates = RT_NX;
    return fmi3OK;
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    COMPONENT()
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    int s;
    COMPONENT()
    (void)noSetFMUStatePriorToCurrentPoint;
    s = rt_do_step(&c->m, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->m.d.time;
    return (fmi3Status)s;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "scheduled execution");
}

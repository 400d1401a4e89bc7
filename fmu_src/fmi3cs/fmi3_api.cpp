// The FMI 3.0 entry points (all 75 of fmi3Functions.h) over the version-neutral core
// (fmicore/instance.hpp), for a Co-Simulation FMU without event mode, early return, intermediate
// update, clocks or structural parameters. Per FMI 3.0 here: the fmi3 types and statuses,
// fmi3InstantiateCoSimulation with the instantiation token, the plain-text logger (which may be
// NULL), the nValues arguments, fmi3EnterInitializationMode's experiment arguments and
// fmi3DoStep's out-parameters. Everything else is refused with fmi3Error and a log message.
#include <fmi3Functions.h>

#include <cmath>
#include <string>

#include "../fmicore/instance.hpp"

namespace {

using fmicore::Instance;
using fmicore::Status;
using fmicore::Type;
namespace core = fmicore;

static_assert(sizeof(fmi3ValueReference) == sizeof(std::uint32_t), "value references are 32-bit");

fmi3Status st(Status s) { return static_cast<fmi3Status>(static_cast<int>(s)); }

void emit(const core::LogSink& sink, Status status, const char* category, const std::string& msg) {
    const auto logger = reinterpret_cast<fmi3LogMessageCallback>(sink.callback);
    logger(sink.env, st(status), category, msg.c_str());
}

template <class F>
fmi3Status call(fmi3Instance c, const char* fn, unsigned allowed, F&& body) noexcept {
    return st(core::guarded(c, fn, allowed, std::forward<F>(body)));
}

fmi3Status unsupported(fmi3Instance c, const char* fn, const char* why) noexcept {
    return st(core::unsupported(c, fn, core::kAnyButFatal, why));
}

// A get or set of a type without variables: logs "unknown value reference" for the first one.
template <class T>
fmi3Status no_vars(fmi3Instance c, const char* fn, const char* type, const fmi3ValueReference vr[], size_t nvr,
                   T values, size_t nValues, bool setting, unsigned allowed) {
    return call(c, fn, allowed, [&](Instance& in) {
        if (core::check_counts(in, fn, nvr, nValues) != Status::OK) return Status::Error;
        return core::no_variables_of_type(in, fn, type, vr, nvr, values == nullptr, setting);
    });
}

constexpr const char* kNoClocks = "the FMU has no clocks";
constexpr const char* kCsOnly = "Co-Simulation only";
constexpr const char* kNoEvents = "hasEventMode=\"false\"";

}  // namespace

#define AUV_FMI3_GET_NONE(Name, T)                                                                              \
    fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nv) { \
        return no_vars(c, "fmi3Get" #Name, #Name, vr, nvr, values, nv, false, core::kGetValues);              \
    }
#define AUV_FMI3_SET_NONE(Name, T)                                                                                   \
    fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t nv) { \
        return no_vars(c, "fmi3Set" #Name, #Name, vr, nvr, values, nv, true, core::kSetValues);                     \
    }

extern "C" {

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    const char* fn = "fmi3SetDebugLogging";
    return call(c, fn, core::kAnyButFatal,
                   [&](Instance& in) { return core::set_debug_logging(in, fn, loggingOn, nCategories, categories); });
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage) {
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports Co-Simulation only");
    return nullptr;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String /*resourcePath*/, fmi3Boolean /*visible*/, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean /*earlyReturnAllowed*/,
                                         const fmi3ValueReference /*requiredIntermediateVariables*/[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback /*intermediateUpdate*/) {
    const char* fn = "fmi3InstantiateCoSimulation";
    try {  // no exception may cross the C ABI (the strings below may allocate)
        core::LogSink sink;
        sink.emit = emit;
        sink.callback = reinterpret_cast<void (*)()>(logMessage);  // may be NULL: then nothing is logged
        sink.env = instanceEnvironment;
        sink.instance_name = instanceName ? instanceName : "";
        if (eventModeUsed) {
            core::log_to(sink, Status::Error,
                         std::string(fn) + ": eventModeUsed = true, but the FMU has no event mode (hasEventMode=\"false\")");
            return nullptr;
        }
        if (nRequiredIntermediateVariables > 0) {
            core::log_to(sink, Status::Error,
                         std::string(fn) + ": requiredIntermediateVariables given, but the FMU provides no intermediate "
                                           "update (providesIntermediateUpdate=\"false\")");
            return nullptr;
        }
        // earlyReturnAllowed is accepted either way: the FMU never returns early
        return core::instantiate(fn, core::FmiVersion::v3, instanceName, instantiationToken, "instantiationToken", sink,
                                 loggingOn);
    } catch (...) {
        return nullptr;
    }
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback, fmi3LockPreemptionCallback,
                                               fmi3UnlockPreemptionCallback) {
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation only");
    return nullptr;
}

void fmi3FreeInstance(fmi3Instance c) { core::free_instance(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean /*toleranceDefined*/, fmi3Float64 /*tolerance*/,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    const char* fn = "fmi3EnterInitializationMode";
    return call(c, fn, core::kInstantiated, [&](Instance& in) {
        if (core::setup_experiment(in, fn, startTime, stopTimeDefined, stopTime) != Status::OK) return Status::Error;
        return core::enter_initialization(in);
    });
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    const char* fn = "fmi3ExitInitializationMode";
    return call(c, fn, core::kInitializationMode, [&](Instance& in) { return core::exit_initialization(in, fn); });
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { return unsupported(c, "fmi3EnterEventMode", kNoEvents); }

fmi3Status fmi3Terminate(fmi3Instance c) {
    return call(c, "fmi3Terminate", core::kStepComplete, [&](Instance& in) { return core::terminate(in); });
}

fmi3Status fmi3Reset(fmi3Instance c) {
    return call(c, "fmi3Reset", core::kAnyButFatal, [&](Instance& in) { return core::reset(in); });
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    const char* fn = "fmi3GetFloat64";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Float64, "Float64", vr, nvr, values, nValues,
                                [](const core::Slave& s, std::size_t k) { return s.get_float64(k); });
    });
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    const char* fn = "fmi3GetBoolean";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Boolean, "Boolean", vr, nvr, values, nValues,
                                [](const core::Slave& s, std::size_t k) { return s.get_boolean(k); });
    });
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    const char* fn = "fmi3SetFloat64";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Float64, "Float64", vr, nvr, values, nValues, [](double x) { return std::isfinite(x); },
            [](core::Slave& s, std::size_t k, double x) { s.set_float64(k, x); });
    });
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    const char* fn = "fmi3SetBoolean";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Boolean, "Boolean", vr, nvr, values, nValues, [](fmi3Boolean) { return true; },
            [](core::Slave& s, std::size_t k, fmi3Boolean x) { s.set_boolean(k, x); });
    });
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    const char* fn = "fmi3GetInt32";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Int32, "Int32", vr, nvr, values, nValues,
                                [](const core::Slave& s, std::size_t k) { return s.get_int32(k); });
    });
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    const char* fn = "fmi3SetInt32";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Int32, "Int32", vr, nvr, values, nValues, [](fmi3Int32) { return true; },
            [](core::Slave& s, std::size_t k, fmi3Int32 x) { s.set_int32(k, x); });
    });
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    const char* fn = "fmi3GetString";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::String, "String", vr, nvr, values, nValues,
                                [](const core::Slave& s, std::size_t k) -> fmi3String { return s.get_string(k); });
    });
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    const char* fn = "fmi3SetString";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::String, "String", vr, nvr, values, nValues, [](fmi3String x) { return x != nullptr; },
            [](core::Slave& s, std::size_t k, fmi3String x) { s.set_string(k, x); });
    });
}

AUV_FMI3_GET_NONE(Float32, fmi3Float32)
AUV_FMI3_GET_NONE(Int8, fmi3Int8)
AUV_FMI3_GET_NONE(UInt8, fmi3UInt8)
AUV_FMI3_GET_NONE(Int16, fmi3Int16)
AUV_FMI3_GET_NONE(UInt16, fmi3UInt16)
AUV_FMI3_GET_NONE(UInt32, fmi3UInt32)
AUV_FMI3_GET_NONE(Int64, fmi3Int64)
AUV_FMI3_GET_NONE(UInt64, fmi3UInt64)
AUV_FMI3_SET_NONE(Float32, fmi3Float32)
AUV_FMI3_SET_NONE(Int8, fmi3Int8)
AUV_FMI3_SET_NONE(UInt8, fmi3UInt8)
AUV_FMI3_SET_NONE(Int16, fmi3Int16)
AUV_FMI3_SET_NONE(UInt16, fmi3UInt16)
AUV_FMI3_SET_NONE(UInt32, fmi3UInt32)
AUV_FMI3_SET_NONE(Int64, fmi3Int64)
AUV_FMI3_SET_NONE(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    return no_vars(c, "fmi3GetBinary", "Binary", vr, nvr, valueSizes ? values : nullptr, nValues, false,
                   core::kGetValues);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    return no_vars(c, "fmi3SetBinary", "Binary", vr, nvr, valueSizes ? values : nullptr, nValues, true,
                   core::kSetValues);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    return no_vars(c, "fmi3GetClock", "Clock", vr, nvr, values, nvr, false, core::kAnyButFatal);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    return no_vars(c, "fmi3SetClock", "Clock", vr, nvr, values, nvr, true, core::kAnyButFatal);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference, size_t*) {
    return unsupported(c, "fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies=\"false\"");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference, size_t[], fmi3ValueReference[], size_t[],
                                       fmi3DependencyKind[], size_t) {
    return unsupported(c, "fmi3GetVariableDependencies", "providesPerElementDependencies=\"false\"");
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState* FMUState) {
    const char* fn = "fmi3GetFMUState";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::get_state(in, fn, FMUState); });
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    const char* fn = "fmi3SetFMUState";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::set_state(in, fn, FMUState); });
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState* FMUState) {
    const char* fn = "fmi3FreeFMUState";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::free_state(in, fn, FMUState); });
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t* size) {
    const char* fn = "fmi3SerializedFMUStateSize";
    return call(c, fn, core::kStates,
                   [&](Instance& in) { return core::serialized_state_size(in, fn, FMUState, size); });
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    const char* fn = "fmi3SerializeFMUState";
    return call(c, fn, core::kStates,
                   [&](Instance& in) { return core::serialize_state(in, fn, FMUState, serializedState, size); });
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState* FMUState) {
    const char* fn = "fmi3DeserializeFMUState";
    return call(c, fn, core::kStates,
                   [&](Instance& in) { return core::deserialize_state(in, fn, serializedState, size, FMUState); });
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3ValueReference[],
                                        size_t, const fmi3Float64[], size_t, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=\"false\"");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3ValueReference[],
                                    size_t, const fmi3Float64[], size_t, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=\"false\"");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return unsupported(c, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference[], size_t, fmi3Float64[],
                                  fmi3IntervalQualifier[]) {
    return unsupported(c, "fmi3GetIntervalDecimal", kNoClocks);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference[], size_t, fmi3UInt64[], fmi3UInt64[],
                                   fmi3IntervalQualifier[]) {
    return unsupported(c, "fmi3GetIntervalFraction", kNoClocks);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference[], size_t, fmi3Float64[]) {
    return unsupported(c, "fmi3GetShiftDecimal", kNoClocks);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference[], size_t, fmi3UInt64[], fmi3UInt64[]) {
    return unsupported(c, "fmi3GetShiftFraction", kNoClocks);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3Float64[]) {
    return unsupported(c, "fmi3SetIntervalDecimal", kNoClocks);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3UInt64[],
                                   const fmi3UInt64[]) {
    return unsupported(c, "fmi3SetIntervalFraction", kNoClocks);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3Float64[]) {
    return unsupported(c, "fmi3SetShiftDecimal", kNoClocks);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3UInt64[],
                                const fmi3UInt64[]) {
    return unsupported(c, "fmi3SetShiftFraction", kNoClocks);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return unsupported(c, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates=\"false\"");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean*, fmi3Boolean*, fmi3Boolean*, fmi3Boolean*,
                                    fmi3Boolean*, fmi3Float64*) {
    return unsupported(c, "fmi3UpdateDiscreteStates", kNoEvents);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return unsupported(c, "fmi3EnterContinuousTimeMode", kCsOnly); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean, fmi3Boolean*, fmi3Boolean*) {
    return unsupported(c, "fmi3CompletedIntegratorStep", kCsOnly);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64) { return unsupported(c, "fmi3SetTime", kCsOnly); }

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64[], size_t) {
    return unsupported(c, "fmi3SetContinuousStates", kCsOnly);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetContinuousStateDerivatives", kCsOnly);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetEventIndicators", kCsOnly);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetContinuousStates", kCsOnly);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64[], size_t) {
    return unsupported(c, "fmi3GetNominalsOfContinuousStates", kCsOnly);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t*) {
    return unsupported(c, "fmi3GetNumberOfEventIndicators", kCsOnly);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t*) {
    return unsupported(c, "fmi3GetNumberOfContinuousStates", kCsOnly);
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterStepMode", "without event mode the FMU enters Step Mode at fmi3ExitInitializationMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference[], size_t, const fmi3Int32[], fmi3Float64[],
                                    size_t) {
    return unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=\"0\"");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean /*noSetFMUStatePriorToCurrentPoint*/, fmi3Boolean* eventHandlingNeeded,
                      fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
    const char* fn = "fmi3DoStep";
    return call(c, fn, core::kStepComplete, [&](Instance& in) {
        if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
            return core::fail(in, fn,
                              "eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime is NULL");
        const Status s = core::do_step(in, fn, currentCommunicationPoint, communicationStepSize);
        *eventHandlingNeeded = fmi3False;
        *terminateSimulation = fmi3False;
        *earlyReturn = fmi3False;
        *lastSuccessfulTime = in.time;  // the end of the step, or the unchanged time if refused
        return s;
    });
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference, fmi3Float64) {
    return unsupported(c, "fmi3ActivateModelPartition", kNoClocks);
}

}  // extern "C"

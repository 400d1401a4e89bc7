// The 34 FMI 2.0 Co-Simulation entry points over the version-neutral core (fmicore/instance.hpp),
// which holds the state machine, the checks, the step limits and the FMU state blobs.
// Per FMI 2.0 here: the fmi2 types and statuses, fmi2Instantiate's GUID and fmuType, the
// %-doubling logger (its message is a printf format), fmi2SetupExperiment and the Get*Status calls.
#include <fmi2Functions.h>

#include <cmath>
#include <string>

#include "../fmicore/instance.hpp"

namespace {

using fmicore::Instance;
using fmicore::Status;
using fmicore::Type;
namespace core = fmicore;

static_assert(sizeof(fmi2ValueReference) == sizeof(std::uint32_t), "value references are 32-bit");

fmi2Status st(Status s) { return static_cast<fmi2Status>(static_cast<int>(s)); }

std::string double_percent(const std::string& s) {
    std::string o;
    o.reserve(s.size() + 8);
    for (char ch : s) {
        o += ch;
        if (ch == '%') o += '%';
    }
    return o;
}

void emit(const core::LogSink& sink, Status status, const char* category, const std::string& msg) {
    const auto logger = reinterpret_cast<fmi2CallbackLogger>(sink.callback);
    const std::string m = double_percent(msg);
    logger(sink.env, sink.instance_name.c_str(), st(status), category, m.c_str());
}

template <class F>
fmi2Status call(fmi2Component c, const char* fn, unsigned allowed, F&& body) noexcept {
    return st(core::guarded(c, fn, allowed, std::forward<F>(body)));
}

fmi2Status unsupported(fmi2Component c, const char* fn, unsigned allowed, const char* why) noexcept {
    return st(core::unsupported(c, fn, allowed, why));
}


}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    const char* fn = "fmi2SetDebugLogging";
    return call(c, fn, core::kAnyButFatal, [&](Instance& in) {
        return core::set_debug_logging(in, fn, loggingOn != fmi2False, nCategories, categories);
    });
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String /*fmuResourceLocation*/, const fmi2CallbackFunctions* functions,
                              fmi2Boolean /*visible*/, fmi2Boolean loggingOn) {
    if (!functions || !functions->logger) return nullptr;  // FMI 2.0 requires a logger
    const char* fn = "fmi2Instantiate";
    core::LogSink sink;
    sink.emit = emit;
    sink.callback = reinterpret_cast<void (*)()>(functions->logger);
    sink.env = functions->componentEnvironment;
    if (fmuType != fmi2CoSimulation) {
        try {  // no exception may cross the C ABI
            sink.instance_name = instanceName ? instanceName : "";
            core::log_to(sink, Status::Error,
                         std::string(fn) + ": " + core::model_info().model_identifier +
                             " supports Co-Simulation only (fmuType must be fmi2CoSimulation)");
        } catch (...) {
        }
        return nullptr;
    }
    return core::instantiate(fn, core::FmiVersion::v2, instanceName, fmuGUID, "GUID", sink, loggingOn != fmi2False);
}

void fmi2FreeInstance(fmi2Component c) { core::free_instance(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean /*toleranceDefined*/, fmi2Real /*tolerance*/,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    const char* fn = "fmi2SetupExperiment";
    return call(c, fn, core::kInstantiated, [&](Instance& in) {
        return core::setup_experiment(in, fn, startTime, stopTimeDefined != fmi2False, stopTime);
    });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return call(c, "fmi2EnterInitializationMode", core::kInstantiated,
                   [&](Instance& in) { return core::enter_initialization(in); });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    const char* fn = "fmi2ExitInitializationMode";
    return call(c, fn, core::kInitializationMode, [&](Instance& in) { return core::exit_initialization(in, fn); });
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return call(c, "fmi2Terminate", core::kStepComplete | core::kStepFailed | core::kStepCanceled,
                   [&](Instance& in) { return core::terminate(in); });
}

fmi2Status fmi2Reset(fmi2Component c) {
    return call(c, "fmi2Reset", core::kAnyButFatal, [&](Instance& in) { return core::reset(in); });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    const char* fn = "fmi2GetReal";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Float64, "Real", vr, nvr, value, nvr,
                                [](const core::Slave& s, std::size_t k) { return s.get_float64(k); });
    });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    const char* fn = "fmi2GetInteger";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Int32, "Integer", vr, nvr, value, nvr,
                                [](const core::Slave& s, std::size_t k) -> fmi2Integer { return s.get_int32(k); });
    });
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    const char* fn = "fmi2GetBoolean";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::Boolean, "Boolean", vr, nvr, value, nvr,
                                [](const core::Slave& s, std::size_t k) -> fmi2Boolean {
                                    return s.get_boolean(k) ? fmi2True : fmi2False;
                                });
    });
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    const char* fn = "fmi2GetString";
    return call(c, fn, core::kGetValues, [&](Instance& in) {
        return core::get_values(in, fn, Type::String, "String", vr, nvr, value, nvr,
                                [](const core::Slave& s, std::size_t k) -> fmi2String { return s.get_string(k); });
    });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    const char* fn = "fmi2SetReal";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Float64, "Real", vr, nvr, value, nvr, [](double x) { return std::isfinite(x); },
            [](core::Slave& s, std::size_t k, double x) { s.set_float64(k, x); });
    });
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    const char* fn = "fmi2SetInteger";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Int32, "Integer", vr, nvr, value, nvr, [](fmi2Integer) { return true; },
            [](core::Slave& s, std::size_t k, fmi2Integer x) { s.set_int32(k, x); });
    });
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    const char* fn = "fmi2SetBoolean";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::Boolean, "Boolean", vr, nvr, value, nvr, [](fmi2Boolean) { return true; },
            [](core::Slave& s, std::size_t k, fmi2Boolean x) { s.set_boolean(k, x != fmi2False); });
    });
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    const char* fn = "fmi2SetString";
    return call(c, fn, core::kSetValues, [&](Instance& in) {
        return core::set_values(
            in, fn, Type::String, "String", vr, nvr, value, nvr, [](fmi2String x) { return x != nullptr; },
            [](core::Slave& s, std::size_t k, fmi2String x) { s.set_string(k, x); });
    });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2GetFMUstate";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::get_state(in, fn, FMUstate); });
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const char* fn = "fmi2SetFMUstate";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::set_state(in, fn, FMUstate); });
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2FreeFMUstate";
    return call(c, fn, core::kStates, [&](Instance& in) { return core::free_state(in, fn, FMUstate); });
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
    const char* fn = "fmi2SerializedFMUstateSize";
    return call(c, fn, core::kStates,
                   [&](Instance& in) { return core::serialized_state_size(in, fn, FMUstate, size); });
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    const char* fn = "fmi2SerializeFMUstate";
    return call(c, fn, core::kStates, [&](Instance& in) {
        return core::serialize_state(in, fn, FMUstate, reinterpret_cast<unsigned char*>(serializedState), size);
    });
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2DeSerializeFMUstate";
    return call(c, fn, core::kStates, [&](Instance& in) {
        return core::deserialize_state(in, fn, reinterpret_cast<const unsigned char*>(serializedState), size,
                                       FMUstate);
    });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[]) {
    return unsupported(c, "fmi2GetDirectionalDerivative", core::kGetValues, "providesDirectionalDerivative=\"false\"");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                       const fmi2Real[]) {
    return unsupported(c, "fmi2SetRealInputDerivatives",
                       core::kInstantiated | core::kInitializationMode | core::kStepComplete,
                       "canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                        fmi2Real[]) {
    return unsupported(c, "fmi2GetRealOutputDerivatives",
                       core::kStepComplete | core::kStepFailed | core::kStepCanceled | core::kTerminated | core::kError,
                       "maxOutputDerivativeOrder=\"0\"");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean /*noSetFMUStatePriorToCurrentPoint*/) {
    const char* fn = "fmi2DoStep";
    return call(c, fn, core::kStepComplete, [&](Instance& in) {
        return core::do_step(in, fn, currentCommunicationPoint, communicationStepSize);
    });
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", core::kAnyButFatal,
                       "canRunAsynchronuously=\"false\": no step is ever pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind, fmi2Status*) {
    return unsupported(c, "fmi2GetStatus", core::kAnyButFatal,
                       "no asynchronous steps; only fmi2GetRealStatus(fmi2LastSuccessfulTime) and "
                       "fmi2GetBooleanStatus(fmi2Terminated) answer");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    const char* fn = "fmi2GetRealStatus";
    return call(c, fn, core::kStatusQuery, [&](Instance& in) {
        if (s != fmi2LastSuccessfulTime)
            return core::fail(in, fn, "not supported for this status kind (only fmi2LastSuccessfulTime)");
        if (!value) return core::fail(in, fn, "value is NULL");
        *value = in.time;
        return Status::OK;
    });
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind, fmi2Integer*) {
    return unsupported(c, "fmi2GetIntegerStatus", core::kAnyButFatal, "no Integer status is defined by FMI 2.0");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    const char* fn = "fmi2GetBooleanStatus";
    return call(c, fn, core::kStatusQuery, [&](Instance& in) {
        if (s != fmi2Terminated) return core::fail(in, fn, "not supported for this status kind (only fmi2Terminated)");
        if (!value) return core::fail(in, fn, "value is NULL");
        *value = fmi2False;  // the plant never asks to end the simulation
        return Status::OK;
    });
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind, fmi2String*) {
    return unsupported(c, "fmi2GetStringStatus", core::kAnyButFatal,
                       "no asynchronous steps, so no pending status string");
}

}  // extern "C"

// The version-neutral Co-Simulation core shared by the FMI 2.0 (fmi2cs/fmi2_api.cpp) and FMI 3.0
// (fmi3cs/fmi3_api.cpp) entry points: the instance, the state machine, logging, the exception
// firewall, value access by value reference, the step checks and limits, and FMU state blobs.
// - An illegal call logs "<function>: illegal call in state <state>" and returns Error.
// - Stricter than FMI: an Error leaves the instance exactly as before the call.
// - No C++ exception crosses the C ABI; an internal failure is Fatal.
// The entry points only translate their FMI types and argument conventions into these calls.
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <new>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "model_info.hpp"
#include "slave.hpp"

namespace fmicore {

/// Same numbering as fmi2Status/fmi3Status (OK .. Fatal).
enum class Status : int { OK = 0, Warning = 1, Discard = 2, Error = 3, Fatal = 4 };

/// State-machine states as bit flags; kStepComplete is FMI 3.0's Step Mode.
enum Machine : unsigned {
    kInstantiated = 1u << 0,
    kInitializationMode = 1u << 1,
    kStepComplete = 1u << 2,
    kStepFailed = 1u << 3,
    kStepCanceled = 1u << 4,
    kTerminated = 1u << 5,
    kError = 1u << 6,
    kFatal = 1u << 7,
};

constexpr unsigned kAnyButFatal = kInstantiated | kInitializationMode | kStepComplete | kStepFailed |
                                  kStepCanceled | kTerminated | kError;
constexpr unsigned kGetValues =
    kInitializationMode | kStepComplete | kStepFailed | kStepCanceled | kTerminated | kError;
constexpr unsigned kSetValues = kInstantiated | kInitializationMode | kStepComplete;
constexpr unsigned kStates = kAnyButFatal;
constexpr unsigned kStatusQuery = kStepComplete | kStepFailed | kStepCanceled | kTerminated;

struct Instance;

/// The importer's logger behind a version-neutral face: emit() calls callback (the importer's
/// function, cast back to its own type by the entry points) with env and the instance name.
struct LogSink {
    using Emit = void (*)(const LogSink& sink, Status status, const char* category, const std::string& message);
    Emit emit = nullptr;
    void (*callback)() = nullptr;
    void* env = nullptr;
    std::string instance_name;
};

/// An FMU state of fmiGetFMUState: a serialized blob owned by its instance.
struct StoredState {
    std::uint64_t tag = 0;
    std::vector<unsigned char> blob;
};

/// One FMU instance. Importers never see its address: they hold a handle of the registry
/// (registry.hpp), which the entry points turn back into the instance.
struct Instance {
    FmiVersion version = FmiVersion::v2;
    LogSink sink;
    bool logging_on = false;
    std::vector<bool> category_on;
    unsigned state = kInstantiated;
    bool stop_defined = false;
    double start_time = 0.0;
    double stop_time = 0.0;
    double time = 0.0;
    const ModelInfo* info = nullptr;
    std::string token;  ///< GUID (FMI 2.0) or instantiationToken (FMI 3.0)
    std::vector<long> float_index;  ///< vr -> index into info->variables, or -1
    std::vector<long> bool_index;
    std::vector<long> int_index;
    std::vector<long> string_index;
    std::unique_ptr<Slave> slave;
    std::set<StoredState*> states;

    Instance() = default;
    Instance(const Instance&) = delete;
    Instance& operator=(const Instance&) = delete;
    ~Instance();  ///< frees the FMU states it still owns
};

/// The vr -> table index map of one type.
inline std::vector<long>& index_table(Instance& in, Type type) {
    switch (type) {
        case Type::Float64: return in.float_index;
        case Type::Boolean: return in.bool_index;
        case Type::Int32: return in.int_index;
        case Type::String: break;
    }
    return in.string_index;
}
inline const std::vector<long>& index_table(const Instance& in, Type type) {
    return index_table(const_cast<Instance&>(in), type);
}

/// The state's name in the FMI version of the instance ("StepComplete" / "StepMode", ...).
const char* state_name(const Instance& in, unsigned state);

/// Logs through the sink: Warning and worse always, OK only with debug logging on for the category.
void log(const Instance& in, Status status, const std::string& msg) noexcept;
/// Logs "<fn>: <what>" as an error and returns Status::Error.
Status fail(const Instance& in, const char* fn, const std::string& what);
/// Logs through a sink that has no instance yet (instantiation failures).
void log_to(const LogSink& sink, Status status, const std::string& msg) noexcept;

/// The live instance behind a handle, or nullptr if it is none (freed, or not one of ours); the
/// handle itself is never dereferenced.
Instance* as_instance(void* handle) noexcept;

/// Runs body(Instance&) -> Status inside the state check and the exception firewall.
template <class F>
Status guarded(void* handle, const char* fn, unsigned allowed, F&& body) noexcept {
    Instance* in = as_instance(handle);
    if (!in) return Status::Error;  // no live instance, so no logger to tell: a freed one's is gone
    try {
        if (!(in->state & allowed)) {
            log(*in, Status::Error, std::string(fn) + ": illegal call in state " + state_name(*in, in->state));
            return Status::Error;
        }
        if (in->logging_on) log(*in, Status::OK, fn);
        return body(*in);
    } catch (const std::bad_alloc&) {
        in->state = kFatal;
        log(*in, Status::Fatal, std::string(fn) + ": out of memory");
    } catch (const std::exception& e) {
        in->state = kFatal;
        log(*in, Status::Fatal, std::string(fn) + ": internal error: " + e.what());
    } catch (...) {
        in->state = kFatal;
        log(*in, Status::Fatal, std::string(fn) + ": internal error (unknown exception)");
    }
    return Status::Fatal;
}

/// A function the FMU does not support: Error with "not supported (<why>)".
Status unsupported(void* handle, const char* fn, unsigned allowed, const char* why) noexcept;

// ---- life cycle -------------------------------------------------------------------------------

/// A new instance after checking the name and the interface token: its handle, or nullptr
/// (logged to sink) if refused. token_name is "GUID" or "instantiationToken".
void* instantiate(const char* fn, FmiVersion version, const char* instance_name, const char* token,
                  const char* token_name, const LogSink& sink, bool logging_on) noexcept;
/// Frees a live instance; a handle that is not live (freed already, never ours) is ignored.
void free_instance(void* handle) noexcept;

Status set_debug_logging(Instance& in, const char* fn, bool on, std::size_t n, const char* const categories[]);
/// Checks and stores the experiment's start and stop time (nothing stored on error).
Status setup_experiment(Instance& in, const char* fn, double start_time, bool stop_defined, double stop_time);
Status enter_initialization(Instance& in);
Status exit_initialization(Instance& in, const char* fn);
Status terminate(Instance& in);
Status reset(Instance& in);

// ---- values by value reference ----------------------------------------------------------------

/// Index into the table of vr for type, or -1; kTimeIndex for the independent variable of FMI 3.0.
constexpr long kTimeIndex = -2;
long lookup(const Instance& in, Type type, std::uint32_t vr);
std::string unknown_vr(const char* type, std::uint32_t vr);
/// Whether a variable may be set in the instance's state; if not, why says so.
bool check_settable(const Instance& in, const Variable& v, std::string& why);
/// The scalar-count check of FMI 3.0 (nValues == nValueReferences); FMI 2.0 passes nvr.
Status check_counts(const Instance& in, const char* fn, std::size_t nvr, std::size_t nvalues);

/// "<x> is not finite" for set_values' message (a NULL string for String values).
std::string not_finite_text(double x);
std::string not_finite_text(const char* x);

/// Gets values of variables of one type; read(slave, index) reads one and converts it.
template <class VR, class T, class Read>
Status get_values(Instance& in, const char* fn, Type type, const char* type_name, const VR* vr, std::size_t nvr,
                  T* value, std::size_t nvalues, Read&& read) {
    if (check_counts(in, fn, nvr, nvalues) != Status::OK) return Status::Error;
    if (nvr == 0) return Status::OK;
    if (!vr || !value) return fail(in, fn, "vr or value is NULL");
    bool any_output = false;
    for (std::size_t i = 0; i < nvr; ++i) {
        const long k = lookup(in, type, vr[i]);
        if (k == kTimeIndex) continue;
        if (k < 0) return fail(in, fn, unknown_vr(type_name, vr[i]));
        any_output = any_output || in.info->variables[static_cast<std::size_t>(k)].causality == Causality::output;
    }
    if (any_output && in.state == kInitializationMode) {
        std::string e;
        if (!in.slave->refresh_initial_outputs(e)) return fail(in, fn, e);
    }
    for (std::size_t i = 0; i < nvr; ++i) {
        const long k = lookup(in, type, vr[i]);
        if constexpr (std::is_arithmetic<T>::value) {
            if (k == kTimeIndex) {  // only a Float64 reference can be the independent variable
                value[i] = static_cast<T>(in.time);
                continue;
            }
        }
        value[i] = read(*in.slave, static_cast<std::size_t>(k));
    }
    return Status::OK;
}

/// Sets values of variables of one type, all or nothing; finite(value) says whether a value is
/// acceptable, write(slave, index, value) stores one.
template <class VR, class T, class Finite, class Write>
Status set_values(Instance& in, const char* fn, Type type, const char* type_name, const VR* vr, std::size_t nvr,
                  const T* value, std::size_t nvalues, Finite&& finite, Write&& write) {
    if (check_counts(in, fn, nvr, nvalues) != Status::OK) return Status::Error;
    if (nvr == 0) return Status::OK;
    if (!vr || !value) return fail(in, fn, "vr or value is NULL");
    for (std::size_t i = 0; i < nvr; ++i) {
        const long k = lookup(in, type, vr[i]);
        if (k == kTimeIndex)
            return fail(in, fn, "cannot set the independent variable " + in.info->time_name + "; nothing was set");
        if (k < 0) return fail(in, fn, unknown_vr(type_name, vr[i]) + "; nothing was set");
        const Variable& v = in.info->variables[static_cast<std::size_t>(k)];
        std::string why;
        if (!check_settable(in, v, why)) return fail(in, fn, why + "; nothing was set");
        if (!finite(value[i])) return fail(in, fn, v.name + " = " + not_finite_text(value[i]) + "; nothing was set");
    }
    for (std::size_t i = 0; i < nvr; ++i) write(*in.slave, static_cast<std::size_t>(lookup(in, type, vr[i])), value[i]);
    return Status::OK;
}

/// The refusal of a get or set of a type the FMU has no variable of (FMI 2.0 Integer, FMI 3.0 Int8, ...).
Status no_variables_of_type(Instance& in, const char* fn, const char* type_name, const std::uint32_t* vr,
                            std::size_t nvr, bool values_null, bool setting);

// ---- stepping ---------------------------------------------------------------------------------

/// Checks a communication step against the FMI rules and the limits of limits.hpp, then steps the
/// slave and advances the time; on Error nothing changed.
Status do_step(Instance& in, const char* fn, double t_c, double h);

// ---- FMU states -------------------------------------------------------------------------------

Status get_state(Instance& in, const char* fn, void** state);
Status set_state(Instance& in, const char* fn, void* state);
Status free_state(Instance& in, const char* fn, void** state);
Status serialized_state_size(Instance& in, const char* fn, void* state, std::size_t* size);
Status serialize_state(Instance& in, const char* fn, void* state, unsigned char* out, std::size_t size);
Status deserialize_state(Instance& in, const char* fn, const unsigned char* bytes, std::size_t size, void** state);

}  // namespace fmicore

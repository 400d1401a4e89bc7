// The 34 FMI 2.0 Co-Simulation entry points, generic over a Slave (slave.hpp).
// - State machine of FMI 2.0 CS (section 4.2.4); an illegal call logs
//   "<function>: illegal call in state <state>" and returns fmi2Error.
// - Stricter than FMI 2.0: an fmi2Error leaves the instance exactly as before the call.
// - Exception firewall: no C++ exception crosses the C ABI; an internal failure is fmi2Fatal.
// - Log messages are formatted first and passed as the format string with every '%' doubled.
#include <fmi2Functions.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <new>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "slave.hpp"

namespace {

using fmi2cs::Causality;
using fmi2cs::ModelInfo;
using fmi2cs::Slave;
using fmi2cs::Type;
using fmi2cs::Variability;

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

const char* state_name(unsigned s) {
    switch (s) {
        case kInstantiated: return "Instantiated";
        case kInitializationMode: return "InitializationMode";
        case kStepComplete: return "StepComplete";
        case kStepFailed: return "StepFailed";
        case kStepCanceled: return "StepCanceled";
        case kTerminated: return "Terminated";
        case kError: return "Error";
        case kFatal: return "Fatal";
    }
    return "Unknown";
}

constexpr unsigned kAnyButFatal = kInstantiated | kInitializationMode | kStepComplete | kStepFailed |
                                  kStepCanceled | kTerminated | kError;
constexpr unsigned kGetValues =
    kInitializationMode | kStepComplete | kStepFailed | kStepCanceled | kTerminated | kError;
constexpr unsigned kSetValues = kInstantiated | kInitializationMode | kStepComplete;
constexpr unsigned kStates = kAnyButFatal;
constexpr unsigned kStatusQuery = kStepComplete | kStepFailed | kStepCanceled | kTerminated;

constexpr std::uint32_t kInstanceMagic = 0x32494d46u;       // "FMI2"
constexpr std::uint64_t kStateTag = 0x65746174533249ULL;    // "I2State"
constexpr char kBlobMagic[8] = {'F', 'M', 'I', '2', 'C', 'S', 'S', 'T'};
constexpr std::uint32_t kBlobVersion = 1;

struct Instance;

struct StoredState {
    std::uint64_t tag = kStateTag;
    std::vector<unsigned char> blob;
};

// Generic part of a serialized state (trivially copyable).
struct GenericState {
    std::uint32_t machine;
    std::uint32_t stop_defined;
    double start_time;
    double stop_time;
    double time;
};
static_assert(std::is_trivially_copyable<GenericState>::value, "memcpy-able");

struct BlobHeader {
    char magic[8];
    std::uint32_t version;
    std::uint32_t header_size;
    std::uint64_t payload_size;
    char guid[48];
    std::uint64_t checksum;  // FNV-1a 64 of the payload
};
static_assert(std::is_trivially_copyable<BlobHeader>::value, "memcpy-able");

struct Instance {
    std::uint32_t magic = kInstanceMagic;
    std::string name;
    fmi2CallbackLogger logger = nullptr;
    fmi2ComponentEnvironment env = nullptr;
    bool logging_on = false;
    std::vector<bool> category_on;
    unsigned state = kInstantiated;
    bool stop_defined = false;
    double start_time = 0.0;
    double stop_time = 0.0;
    double time = 0.0;
    const ModelInfo* info = nullptr;
    std::string guid;
    std::vector<long> real_index;  // vr -> index into info->variables, or -1
    std::vector<long> bool_index;
    std::unique_ptr<Slave> slave;
    std::set<StoredState*> states;
};

std::string double_percent(const std::string& s) {
    std::string o;
    o.reserve(s.size() + 8);
    for (char ch : s) {
        o += ch;
        if (ch == '%') o += '%';
    }
    return o;
}

void raw_log(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char* name, fmi2Status status,
             const char* category, const std::string& msg) noexcept {
    if (!logger) return;
    try {
        const std::string m = double_percent(msg);
        logger(env, name ? name : "", status, category, m.c_str());
    } catch (...) {
        // never let logging throw across the ABI
    }
}

long category_index(const Instance& in, const char* category) {
    for (std::size_t i = 0; i < in.info->log_categories.size(); ++i)
        if (in.info->log_categories[i].name == category) return static_cast<long>(i);
    return -1;
}

void log(const Instance& in, fmi2Status status, const std::string& msg) noexcept {
    const char* category = "logStatusError";
    switch (status) {
        case fmi2OK: category = "logCalls"; break;
        case fmi2Warning: category = "logStatusWarning"; break;
        case fmi2Discard:
        case fmi2Error: category = "logStatusError"; break;
        case fmi2Fatal: category = "logStatusFatal"; break;
        case fmi2Pending: category = "logCalls"; break;
    }
    if (status == fmi2OK || status == fmi2Pending) {
        // debug information only when asked for
        if (!in.logging_on) return;
        const long k = category_index(in, category);
        if (k >= 0 && !in.category_on[static_cast<std::size_t>(k)]) return;
    }
    raw_log(in.logger, in.env, in.name.c_str(), status, category, msg);
}

fmi2Status fail(const Instance& in, const char* fn, const std::string& what) {
    log(in, fmi2Error, std::string(fn) + ": " + what);
    return fmi2Error;
}

std::string fmt(const char* f, double a) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, a);
    return buf;
}

// Shortest decimal form that reads back as the same double (like Python's repr).
std::string repr(double x) {
    char buf[40];
    for (int prec = 1; prec <= 17; ++prec) {
        std::snprintf(buf, sizeof buf, "%.*g", prec, x);
        if (std::strtod(buf, nullptr) == x) break;
    }
    return buf;
}

Instance* as_instance(fmi2Component c) {
    auto* in = static_cast<Instance*>(c);
    if (!in || in->magic != kInstanceMagic) return nullptr;
    return in;
}

// Runs body inside the state check and the exception firewall.
template <class F>
fmi2Status guarded(fmi2Component c, const char* fn, unsigned allowed, F&& body) noexcept {
    Instance* in = as_instance(c);
    if (!in) return fmi2Error;  // nothing to log to
    try {
        if (!(in->state & allowed)) {
            log(*in, fmi2Error, std::string(fn) + ": illegal call in state " + state_name(in->state));
            return fmi2Error;
        }
        if (in->logging_on) log(*in, fmi2OK, fn);
        return body(*in);
    } catch (const std::bad_alloc&) {
        in->state = kFatal;
        log(*in, fmi2Fatal, std::string(fn) + ": out of memory");
    } catch (const std::exception& e) {
        in->state = kFatal;
        log(*in, fmi2Fatal, std::string(fn) + ": internal error: " + e.what());
    } catch (...) {
        in->state = kFatal;
        log(*in, fmi2Fatal, std::string(fn) + ": internal error (unknown exception)");
    }
    return fmi2Fatal;
}

fmi2Status unsupported(fmi2Component c, const char* fn, unsigned allowed, const char* why) noexcept {
    return guarded(c, fn, allowed, [&](Instance& in) { return fail(in, fn, std::string("not supported (") + why + ")"); });
}

// vr lookup: index into the variable table, or -1 (with a message naming the reference).
long lookup(const Instance& in, Type type, fmi2ValueReference vr) {
    const std::vector<long>& table = type == Type::Real ? in.real_index : in.bool_index;
    if (vr >= table.size()) return -1;
    return table[vr];
}

std::string unknown_vr(const char* type, fmi2ValueReference vr) {
    return std::string("unknown value reference ") + std::to_string(vr) + " (no " + type + " variable has it)";
}

// Validates a set of values (all before any is applied).
bool check_settable(const Instance& in, const fmi2cs::Variable& v, std::string& why) {
    if (v.causality == Causality::output) {
        why = "cannot set output " + v.name;
        return false;
    }
    if (v.causality == Causality::parameter && v.variability == Variability::fixed &&
        !(in.state & (kInstantiated | kInitializationMode))) {
        why = "fixed parameter " + v.name + " cannot be set after initialization (state " +
              state_name(in.state) + ")";
        return false;
    }
    return true;
}

std::vector<unsigned char> serialize(const Instance& in) {
    GenericState g{};
    g.machine = in.state;
    g.stop_defined = in.stop_defined ? 1u : 0u;
    g.start_time = in.start_time;
    g.stop_time = in.stop_time;
    g.time = in.time;
    const std::size_t slave_size = in.slave->state_size();
    const std::size_t payload = sizeof(GenericState) + slave_size;
    std::vector<unsigned char> blob(sizeof(BlobHeader) + payload);
    unsigned char* p = blob.data() + sizeof(BlobHeader);
    std::memcpy(p, &g, sizeof g);
    in.slave->save_state(p + sizeof g);
    BlobHeader h{};
    std::memcpy(h.magic, kBlobMagic, sizeof h.magic);
    h.version = kBlobVersion;
    h.header_size = sizeof(BlobHeader);
    h.payload_size = payload;
    std::snprintf(h.guid, sizeof h.guid, "%s", in.guid.c_str());
    h.checksum = fmi2cs::fnv1a64(p, payload);
    std::memcpy(blob.data(), &h, sizeof h);
    return blob;
}

// Checks a blob completely; on success fills g. Names the failed check.
bool check_blob(const Instance& in, const unsigned char* bytes, std::size_t size, GenericState& g,
                std::string& why) {
    if (size < sizeof(BlobHeader)) {
        why = "size check failed: " + std::to_string(size) + " bytes, shorter than the " +
              std::to_string(sizeof(BlobHeader)) + "-byte header";
        return false;
    }
    BlobHeader h;
    std::memcpy(&h, bytes, sizeof h);
    if (std::memcmp(h.magic, kBlobMagic, sizeof h.magic) != 0) {
        why = "magic check failed: not a serialized " + in.info->model_identifier + " FMU state";
        return false;
    }
    if (h.version != kBlobVersion) {
        why = "version check failed: format version " + std::to_string(h.version) + ", expected " +
              std::to_string(kBlobVersion);
        return false;
    }
    const std::size_t payload = sizeof(GenericState) + in.slave->state_size();
    if (h.header_size != sizeof(BlobHeader) || h.payload_size != payload ||
        size != sizeof(BlobHeader) + payload) {
        why = "size check failed: " + std::to_string(size) + " bytes with payload size " +
              std::to_string(h.payload_size) + ", expected " + std::to_string(sizeof(BlobHeader) + payload) +
              " bytes with payload size " + std::to_string(payload);
        return false;
    }
    char expected_guid[sizeof h.guid] = {};
    std::snprintf(expected_guid, sizeof expected_guid, "%s", in.guid.c_str());
    if (std::memcmp(expected_guid, h.guid, sizeof h.guid) != 0) {  // the whole field, padding included
        h.guid[sizeof h.guid - 1] = '\0';
        why = std::string("GUID check failed: state of ") + h.guid + ", this FMU is " + in.guid;
        return false;
    }
    const unsigned char* p = bytes + sizeof(BlobHeader);
    if (fmi2cs::fnv1a64(p, payload) != h.checksum) {
        why = "checksum check failed: the payload is corrupt";
        return false;
    }
    std::memcpy(&g, p, sizeof g);
    if (g.machine != kInstantiated && g.machine != kInitializationMode && g.machine != kStepComplete &&
        g.machine != kTerminated) {
        why = "content check failed: invalid state-machine state " + std::to_string(g.machine);
        return false;
    }
    if (!std::isfinite(g.time) || !std::isfinite(g.start_time) || (g.stop_defined && !std::isfinite(g.stop_time))) {
        why = "content check failed: non-finite time";
        return false;
    }
    // dry run of the slave's own checks on a scratch slave
    std::unique_ptr<Slave> scratch = fmi2cs::create_slave();
    std::string e;
    if (!scratch->load_state(p + sizeof g, g.machine != kInstantiated && g.machine != kInitializationMode, e)) {
        why = "content check failed: " + e;
        return false;
    }
    return true;
}

void apply_blob(Instance& in, const unsigned char* bytes, const GenericState& g) {
    std::string e;
    const unsigned char* p = bytes + sizeof(BlobHeader) + sizeof(GenericState);
    if (!in.slave->load_state(p, g.machine != kInstantiated && g.machine != kInitializationMode, e))
        throw std::runtime_error("state passed its checks but failed to load: " + e);
    in.state = g.machine;
    in.stop_defined = g.stop_defined != 0;
    in.start_time = g.start_time;
    in.stop_time = g.stop_time;
    in.time = g.time;
}

StoredState* owned_state(Instance& in, fmi2FMUstate s) {
    auto* st = static_cast<StoredState*>(s);
    if (!st || in.states.find(st) == in.states.end() || st->tag != kStateTag) return nullptr;
    return st;
}

}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return guarded(c, "fmi2SetDebugLogging", kAnyButFatal, [&](Instance& in) {
        if (nCategories > 0 && !categories) return fail(in, "fmi2SetDebugLogging", "categories is NULL");
        std::vector<bool> on = in.category_on;
        if (nCategories == 0) {
            on.assign(on.size(), loggingOn != fmi2False);
        } else {
            for (size_t i = 0; i < nCategories; ++i) {
                const long k = categories[i] ? category_index(in, categories[i]) : -1;
                if (k < 0)
                    return fail(in, "fmi2SetDebugLogging",
                                std::string("unknown log category '") + (categories[i] ? categories[i] : "(null)") + "'");
                on[static_cast<std::size_t>(k)] = loggingOn != fmi2False;
            }
        }
        in.category_on = on;
        bool any = false;
        for (bool b : on) any = any || b;
        in.logging_on = any;
        return fmi2OK;
    });
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String /*fmuResourceLocation*/, const fmi2CallbackFunctions* functions,
                              fmi2Boolean /*visible*/, fmi2Boolean loggingOn) {
    if (!functions || !functions->logger) return nullptr;  // FMI 2.0 requires a logger
    const fmi2CallbackLogger logger = functions->logger;
    fmi2ComponentEnvironment env = functions->componentEnvironment;
    const char* name = instanceName ? instanceName : "";
    try {
        const ModelInfo& info = fmi2cs::model_info();
        const char* fn = "fmi2Instantiate";
        auto error = [&](const std::string& m) {
            raw_log(logger, env, name, fmi2Error, "logStatusError", std::string(fn) + ": " + m);
            return nullptr;
        };
        if (!instanceName || !*instanceName) return error("instanceName is empty");
        if (fmuType != fmi2CoSimulation)
            return error(info.model_identifier + " supports Co-Simulation only (fmuType must be fmi2CoSimulation)");
        const std::string guid = fmi2cs::interface_guid(info);
        if (!fmuGUID || guid != fmuGUID)
            return error(std::string("GUID ") + (fmuGUID ? fmuGUID : "(null)") + " does not match this FMU's " +
                         guid + " (modelDescription.xml and binary are from different builds)");
        auto in = std::make_unique<Instance>();
        in->name = instanceName;
        in->logger = logger;
        in->env = env;
        in->info = &info;
        in->guid = guid;
        in->category_on.assign(info.log_categories.size(), loggingOn != fmi2False);
        in->logging_on = loggingOn != fmi2False;
        for (std::size_t i = 0; i < info.variables.size(); ++i) {
            const fmi2cs::Variable& v = info.variables[i];
            std::vector<long>& t = v.type == Type::Real ? in->real_index : in->bool_index;
            if (t.size() <= v.vr) t.resize(v.vr + 1, -1);
            t[v.vr] = static_cast<long>(i);
        }
        in->slave = fmi2cs::create_slave();
        log(*in, fmi2OK, "fmi2Instantiate");
        return in.release();
    } catch (const std::exception& e) {
        raw_log(logger, env, name, fmi2Fatal, "logStatusFatal", std::string("fmi2Instantiate: internal error: ") + e.what());
    } catch (...) {
        raw_log(logger, env, name, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: internal error");
    }
    return nullptr;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance* in = as_instance(c);
    if (!in) return;
    try {
        log(*in, fmi2OK, "fmi2FreeInstance");
    } catch (...) {
    }
    for (StoredState* s : in->states) {
        s->tag = 0;
        delete s;
    }
    in->states.clear();
    in->magic = 0;
    delete in;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean /*toleranceDefined*/, fmi2Real /*tolerance*/,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    const char* fn = "fmi2SetupExperiment";
    return guarded(c, fn, kInstantiated, [&](Instance& in) {
        if (!std::isfinite(startTime)) return fail(in, fn, "startTime = " + fmt("%g", startTime) + " is not finite");
        if (stopTimeDefined) {
            if (!std::isfinite(stopTime)) return fail(in, fn, "stopTime = " + fmt("%g", stopTime) + " is not finite");
            if (stopTime < startTime)
                return fail(in, fn, "stopTime = " + repr(stopTime) + " is before startTime = " + repr(startTime));
        }
        in.start_time = startTime;
        in.time = startTime;
        in.stop_defined = stopTimeDefined != fmi2False;
        in.stop_time = in.stop_defined ? stopTime : 0.0;
        return fmi2OK;
    });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return guarded(c, "fmi2EnterInitializationMode", kInstantiated, [&](Instance& in) {
        in.state = kInitializationMode;
        return fmi2OK;
    });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    const char* fn = "fmi2ExitInitializationMode";
    return guarded(c, fn, kInitializationMode, [&](Instance& in) {
        std::string e;
        if (!in.slave->exit_initialization(e)) return fail(in, fn, e);
        in.time = in.start_time;
        in.state = kStepComplete;
        return fmi2OK;
    });
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return guarded(c, "fmi2Terminate", kStepComplete | kStepFailed | kStepCanceled, [&](Instance& in) {
        in.state = kTerminated;
        return fmi2OK;
    });
}

fmi2Status fmi2Reset(fmi2Component c) {
    return guarded(c, "fmi2Reset", kAnyButFatal, [&](Instance& in) {
        in.slave->reset();
        in.state = kInstantiated;
        in.stop_defined = false;
        in.start_time = 0.0;
        in.stop_time = 0.0;
        in.time = 0.0;
        return fmi2OK;
    });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    const char* fn = "fmi2GetReal";
    return guarded(c, fn, kGetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        bool any_output = false;
        for (size_t i = 0; i < nvr; ++i) {
            const long k = lookup(in, Type::Real, vr[i]);
            if (k < 0) return fail(in, fn, unknown_vr("Real", vr[i]));
            any_output = any_output || in.info->variables[static_cast<std::size_t>(k)].causality == Causality::output;
        }
        if (any_output && in.state == kInitializationMode) {
            std::string e;
            if (!in.slave->refresh_initial_outputs(e)) return fail(in, fn, e);
        }
        for (size_t i = 0; i < nvr; ++i)
            value[i] = in.slave->get_real(static_cast<std::size_t>(lookup(in, Type::Real, vr[i])));
        return fmi2OK;
    });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    const char* fn = "fmi2GetInteger";
    return guarded(c, fn, kGetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        return fail(in, fn, unknown_vr("Integer", vr[0]));
    });
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    const char* fn = "fmi2GetBoolean";
    return guarded(c, fn, kGetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        for (size_t i = 0; i < nvr; ++i)
            if (lookup(in, Type::Boolean, vr[i]) < 0) return fail(in, fn, unknown_vr("Boolean", vr[i]));
        for (size_t i = 0; i < nvr; ++i)
            value[i] = in.slave->get_boolean(static_cast<std::size_t>(lookup(in, Type::Boolean, vr[i]))) ? fmi2True : fmi2False;
        return fmi2OK;
    });
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    const char* fn = "fmi2GetString";
    return guarded(c, fn, kGetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        return fail(in, fn, unknown_vr("String", vr[0]));
    });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    const char* fn = "fmi2SetReal";
    return guarded(c, fn, kSetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        for (size_t i = 0; i < nvr; ++i) {
            const long k = lookup(in, Type::Real, vr[i]);
            if (k < 0) return fail(in, fn, unknown_vr("Real", vr[i]));
            const fmi2cs::Variable& v = in.info->variables[static_cast<std::size_t>(k)];
            std::string why;
            if (!check_settable(in, v, why)) return fail(in, fn, why + "; nothing was set");
            if (!std::isfinite(value[i]))
                return fail(in, fn, v.name + " = " + fmt("%g", value[i]) + " is not finite; nothing was set");
        }
        for (size_t i = 0; i < nvr; ++i)
            in.slave->set_real(static_cast<std::size_t>(lookup(in, Type::Real, vr[i])), value[i]);
        return fmi2OK;
    });
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    const char* fn = "fmi2SetInteger";
    return guarded(c, fn, kSetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        return fail(in, fn, unknown_vr("Integer", vr[0]) + "; nothing was set");
    });
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    const char* fn = "fmi2SetBoolean";
    return guarded(c, fn, kSetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        for (size_t i = 0; i < nvr; ++i) {
            const long k = lookup(in, Type::Boolean, vr[i]);
            if (k < 0) return fail(in, fn, unknown_vr("Boolean", vr[i]) + "; nothing was set");
            std::string why;
            if (!check_settable(in, in.info->variables[static_cast<std::size_t>(k)], why))
                return fail(in, fn, why + "; nothing was set");
        }
        for (size_t i = 0; i < nvr; ++i)
            in.slave->set_boolean(static_cast<std::size_t>(lookup(in, Type::Boolean, vr[i])), value[i] != fmi2False);
        return fmi2OK;
    });
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    const char* fn = "fmi2SetString";
    return guarded(c, fn, kSetValues, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        if (!vr || !value) return fail(in, fn, "vr or value is NULL");
        return fail(in, fn, unknown_vr("String", vr[0]) + "; nothing was set");
    });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2GetFMUstate";
    return guarded(c, fn, kStates, [&](Instance& in) {
        if (!FMUstate) return fail(in, fn, "FMUstate is NULL");
        StoredState* st = nullptr;
        if (*FMUstate) {
            st = owned_state(in, *FMUstate);
            if (!st) return fail(in, fn, "*FMUstate is not NULL and not a state of this instance");
        }
        std::vector<unsigned char> blob = serialize(in);
        if (!st) {
            auto fresh = std::make_unique<StoredState>();
            fresh->blob = std::move(blob);
            in.states.insert(fresh.get());
            *FMUstate = fresh.release();
        } else {
            st->blob = std::move(blob);
        }
        return fmi2OK;
    });
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const char* fn = "fmi2SetFMUstate";
    return guarded(c, fn, kStates, [&](Instance& in) {
        StoredState* st = owned_state(in, FMUstate);
        if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
        GenericState g{};
        std::string why;
        if (!check_blob(in, st->blob.data(), st->blob.size(), g, why)) return fail(in, fn, why);
        apply_blob(in, st->blob.data(), g);
        return fmi2OK;
    });
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2FreeFMUstate";
    return guarded(c, fn, kStates, [&](Instance& in) {
        if (!FMUstate) return fail(in, fn, "FMUstate is NULL");
        if (!*FMUstate) return fmi2OK;
        StoredState* st = owned_state(in, *FMUstate);
        if (!st) return fail(in, fn, "*FMUstate is not a state of this instance");
        in.states.erase(st);
        st->tag = 0;
        delete st;
        *FMUstate = nullptr;
        return fmi2OK;
    });
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
    const char* fn = "fmi2SerializedFMUstateSize";
    return guarded(c, fn, kStates, [&](Instance& in) {
        StoredState* st = owned_state(in, FMUstate);
        if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
        if (!size) return fail(in, fn, "size is NULL");
        *size = st->blob.size();
        return fmi2OK;
    });
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    const char* fn = "fmi2SerializeFMUstate";
    return guarded(c, fn, kStates, [&](Instance& in) {
        StoredState* st = owned_state(in, FMUstate);
        if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
        if (!serializedState) return fail(in, fn, "serializedState is NULL");
        if (size < st->blob.size())
            return fail(in, fn, "buffer of " + std::to_string(size) + " bytes is smaller than the state (" +
                                    std::to_string(st->blob.size()) + " bytes, see fmi2SerializedFMUstateSize)");
        std::memcpy(serializedState, st->blob.data(), st->blob.size());
        return fmi2OK;
    });
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate* FMUstate) {
    const char* fn = "fmi2DeSerializeFMUstate";
    return guarded(c, fn, kStates, [&](Instance& in) {
        if (!serializedState) return fail(in, fn, "serializedState is NULL");
        if (!FMUstate) return fail(in, fn, "FMUstate is NULL");
        StoredState* st = nullptr;
        if (*FMUstate) {
            st = owned_state(in, *FMUstate);
            if (!st) return fail(in, fn, "*FMUstate is not NULL and not a state of this instance");
        }
        const auto* bytes = reinterpret_cast<const unsigned char*>(serializedState);
        GenericState g{};
        std::string why;
        if (!check_blob(in, bytes, size, g, why)) return fail(in, fn, "state refused: " + why);
        std::vector<unsigned char> blob(bytes, bytes + size);
        if (!st) {
            auto fresh = std::make_unique<StoredState>();
            fresh->blob = std::move(blob);
            in.states.insert(fresh.get());
            *FMUstate = fresh.release();
        } else {
            st->blob = std::move(blob);
        }
        return fmi2OK;
    });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[]) {
    return unsupported(c, "fmi2GetDirectionalDerivative", kGetValues, "providesDirectionalDerivative=\"false\"");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                       const fmi2Real[]) {
    return unsupported(c, "fmi2SetRealInputDerivatives", kInstantiated | kInitializationMode | kStepComplete,
                       "canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                        fmi2Real[]) {
    return unsupported(c, "fmi2GetRealOutputDerivatives", kStepComplete | kStepFailed | kStepCanceled | kTerminated | kError,
                       "maxOutputDerivativeOrder=\"0\"");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean /*noSetFMUStatePriorToCurrentPoint*/) {
    const char* fn = "fmi2DoStep";
    return guarded(c, fn, kStepComplete, [&](Instance& in) {
        const double t_c = currentCommunicationPoint;
        const double h = communicationStepSize;
        if (!std::isfinite(h) || h <= 0.0)
            return fail(in, fn, "communicationStepSize h = " + repr(h) + " must be finite and > 0");
        if (!std::isfinite(t_c))
            return fail(in, fn, "currentCommunicationPoint = " + fmt("%g", t_c) + " is not finite");
        const double tol = 1e-9 * std::fmax(1.0, std::fabs(in.time));
        if (std::fabs(t_c - in.time) > tol)
            return fail(in, fn, "currentCommunicationPoint = " + repr(t_c) + " s does not match the FMU time " +
                                    repr(in.time) + " s (tolerance " + fmt("%g", tol) + " s)");
        if (in.stop_defined && t_c + h > in.stop_time + 1e-9 * std::fmax(1.0, std::fabs(in.stop_time)))
            return fail(in, fn, "the step would end at " + repr(t_c + h) + " s, beyond stopTime = " +
                                    repr(in.stop_time) + " s");
        std::string e;
        if (!in.slave->do_step(t_c, h, e)) return fail(in, fn, e);
        in.time = t_c + h;
        return fmi2OK;
    });
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", kAnyButFatal, "canRunAsynchronuously=\"false\": no step is ever pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind, fmi2Status*) {
    return unsupported(c, "fmi2GetStatus", kAnyButFatal, "no asynchronous steps; only fmi2GetRealStatus(fmi2LastSuccessfulTime) and fmi2GetBooleanStatus(fmi2Terminated) answer");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    const char* fn = "fmi2GetRealStatus";
    return guarded(c, fn, kStatusQuery, [&](Instance& in) {
        if (s != fmi2LastSuccessfulTime) return fail(in, fn, "not supported for this status kind (only fmi2LastSuccessfulTime)");
        if (!value) return fail(in, fn, "value is NULL");
        *value = in.time;
        return fmi2OK;
    });
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind, fmi2Integer*) {
    return unsupported(c, "fmi2GetIntegerStatus", kAnyButFatal, "no Integer status is defined by FMI 2.0");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    const char* fn = "fmi2GetBooleanStatus";
    return guarded(c, fn, kStatusQuery, [&](Instance& in) {
        if (s != fmi2Terminated) return fail(in, fn, "not supported for this status kind (only fmi2Terminated)");
        if (!value) return fail(in, fn, "value is NULL");
        *value = fmi2False;  // the plant never asks to end the simulation
        return fmi2OK;
    });
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind, fmi2String*) {
    return unsupported(c, "fmi2GetStringStatus", kAnyButFatal, "no asynchronous steps, so no pending status string");
}

}  // extern "C"

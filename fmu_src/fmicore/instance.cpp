#include "instance.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <type_traits>

#include "format.hpp"
#include "limits.hpp"
#include "registry.hpp"

namespace fmicore {

double substeps_needed(double h, double h_max) {
    const double n = std::ceil((h / h_max) * (1.0 - 1e-12));
    return n < 1.0 ? 1.0 : n;
}

namespace {

constexpr std::uint64_t kStateTag = 0x65746174534d46ULL;  // "FMState"
constexpr std::uint32_t kBlobVersion = 1;

// The blob magic carries the FMI version: "FMI2CSST" / "FMI3CSST".
void blob_magic(FmiVersion v, char out[8]) {
    const char m[8] = {'F', 'M', 'I', v == FmiVersion::v2 ? '2' : '3', 'C', 'S', 'S', 'T'};
    std::memcpy(out, m, 8);
}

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

long category_index(const Instance& in, const char* category) {
    for (std::size_t i = 0; i < in.info->log_categories.size(); ++i)
        if (in.info->log_categories[i].name == category) return static_cast<long>(i);
    return -1;
}

const char* category_of(Status status) {
    switch (status) {
        case Status::OK: return "logCalls";
        case Status::Warning: return "logStatusWarning";
        case Status::Discard:
        case Status::Error: return "logStatusError";
        case Status::Fatal: return "logStatusFatal";
    }
    return "logStatusError";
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
    blob_magic(in.version, h.magic);
    h.version = kBlobVersion;
    h.header_size = sizeof(BlobHeader);
    h.payload_size = payload;
    std::snprintf(h.guid, sizeof h.guid, "%s", in.token.c_str());
    h.checksum = fnv1a64(p, payload);
    std::memcpy(blob.data(), &h, sizeof h);
    return blob;
}

// Checks a blob completely; on success fills g. Names the failed check.
bool check_blob(const Instance& in, const unsigned char* bytes, std::size_t size, GenericState& g, std::string& why) {
    if (size < sizeof(BlobHeader)) {
        why = "size check failed: " + std::to_string(size) + " bytes, shorter than the " +
              std::to_string(sizeof(BlobHeader)) + "-byte header";
        return false;
    }
    BlobHeader h;
    std::memcpy(&h, bytes, sizeof h);
    char magic[8];
    blob_magic(in.version, magic);
    if (std::memcmp(h.magic, magic, sizeof h.magic) != 0) {
        char other[8];
        blob_magic(in.version == FmiVersion::v2 ? FmiVersion::v3 : FmiVersion::v2, other);
        if (std::memcmp(h.magic, other, sizeof h.magic) == 0)
            why = std::string("magic check failed: a state of the FMI ") +
                  to_string(in.version == FmiVersion::v2 ? FmiVersion::v3 : FmiVersion::v2) + " " +
                  in.info->model_identifier + " FMU, this is the FMI " + to_string(in.version) + " one";
        else
            why = "magic check failed: not a serialized " + in.info->model_identifier + " FMU state";
        return false;
    }
    if (h.version != kBlobVersion) {
        why = "version check failed: format version " + std::to_string(h.version) + ", expected " +
              std::to_string(kBlobVersion);
        return false;
    }
    // the model's part may have any size (a grown rule base); the model checks it (load_state)
    if (h.header_size != sizeof(BlobHeader) || h.payload_size < sizeof(GenericState) ||
        h.payload_size > size || size != sizeof(BlobHeader) + h.payload_size) {
        why = "size check failed: " + std::to_string(size) + " bytes with header size " +
              std::to_string(h.header_size) + " and payload size " + std::to_string(h.payload_size) + ", expected " +
              std::to_string(sizeof(BlobHeader)) + " + the payload size (at least " +
              std::to_string(sizeof(GenericState)) + ")";
        return false;
    }
    const std::size_t payload = static_cast<std::size_t>(h.payload_size);
    char expected_guid[sizeof h.guid] = {};
    std::snprintf(expected_guid, sizeof expected_guid, "%s", in.token.c_str());
    if (std::memcmp(expected_guid, h.guid, sizeof h.guid) != 0) {  // the whole field, padding included
        h.guid[sizeof h.guid - 1] = '\0';
        why = std::string("GUID check failed: state of ") + h.guid + ", this FMU is " + in.token;
        return false;
    }
    const unsigned char* p = bytes + sizeof(BlobHeader);
    if (fnv1a64(p, payload) != h.checksum) {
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
    std::unique_ptr<Slave> scratch = create_slave();
    std::string e;
    if (!scratch->load_state(p + sizeof g, payload - sizeof g, g.machine != kInstantiated && g.machine != kInitializationMode,
                             e)) {
        why = "content check failed: " + e;
        return false;
    }
    return true;
}

void apply_blob(Instance& in, const unsigned char* bytes, std::size_t size, const GenericState& g) {
    std::string e;
    const unsigned char* p = bytes + sizeof(BlobHeader) + sizeof(GenericState);
    const std::size_t slave_size = size - sizeof(BlobHeader) - sizeof(GenericState);
    if (!in.slave->load_state(p, slave_size, g.machine != kInstantiated && g.machine != kInitializationMode, e))
        throw std::runtime_error("state passed its checks but failed to load: " + e);
    in.state = g.machine;
    in.stop_defined = g.stop_defined != 0;
    in.start_time = g.start_time;
    in.stop_time = g.stop_time;
    in.time = g.time;
}

StoredState* owned_state(Instance& in, void* s) {
    auto* st = static_cast<StoredState*>(s);
    if (!st || in.states.find(st) == in.states.end() || st->tag != kStateTag) return nullptr;
    return st;
}

void store_blob(Instance& in, StoredState* st, std::vector<unsigned char> blob, void** out) {
    if (!st) {
        auto fresh = std::make_unique<StoredState>();
        fresh->tag = kStateTag;
        fresh->blob = std::move(blob);
        in.states.insert(fresh.get());
        *out = fresh.release();
    } else {
        st->blob = std::move(blob);
    }
}

}  // namespace

const char* state_name(const Instance& in, unsigned s) {
    switch (s) {
        case kInstantiated: return "Instantiated";
        case kInitializationMode: return "InitializationMode";
        case kStepComplete: return in.version == FmiVersion::v2 ? "StepComplete" : "StepMode";
        case kStepFailed: return "StepFailed";
        case kStepCanceled: return "StepCanceled";
        case kTerminated: return "Terminated";
        case kError: return "Error";
        case kFatal: return "Fatal";
    }
    return "Unknown";
}

void log_to(const LogSink& sink, Status status, const std::string& msg) noexcept {
    if (!sink.emit || !sink.callback) return;
    try {
        sink.emit(sink, status, category_of(status), msg);
    } catch (...) {
        // never let logging throw across the ABI
    }
}

void log(const Instance& in, Status status, const std::string& msg) noexcept {
    if (status == Status::OK) {
        // debug information only when asked for
        if (!in.logging_on) return;
        const long k = category_index(in, category_of(status));
        if (k >= 0 && !in.category_on[static_cast<std::size_t>(k)]) return;
    }
    log_to(in.sink, status, msg);
}

Status fail(const Instance& in, const char* fn, const std::string& what) {
    log(in, Status::Error, std::string(fn) + ": " + what);
    return Status::Error;
}

Instance* as_instance(void* handle) noexcept { return find_instance(handle); }

Instance::~Instance() {
    for (StoredState* s : states) {
        s->tag = 0;
        delete s;
    }
}

Status unsupported(void* handle, const char* fn, unsigned allowed, const char* why) noexcept {
    return guarded(handle, fn, allowed,
                   [&](Instance& in) { return fail(in, fn, std::string("not supported (") + why + ")"); });
}

std::string not_finite_text(double x) { return shortest(x) + " is not finite"; }
std::string not_finite_text(const char*) { return "NULL, not a string"; }

void Slave::set_int32(std::size_t, std::int32_t) { throw std::logic_error("the model has no Int32 variable"); }
void Slave::set_string(std::size_t, const char*) { throw std::logic_error("the model has no String variable"); }
std::int32_t Slave::get_int32(std::size_t) const { throw std::logic_error("the model has no Int32 variable"); }
const char* Slave::get_string(std::size_t) const { throw std::logic_error("the model has no String variable"); }

void* instantiate(const char* fn, FmiVersion version, const char* instance_name, const char* token,
                  const char* token_name, const LogSink& sink_in, bool logging_on) noexcept {
    LogSink sink;  // the copy (with the name) is made inside the firewall: it may allocate
    sink.emit = sink_in.emit;
    sink.callback = sink_in.callback;
    sink.env = sink_in.env;
    try {
        sink.instance_name = instance_name ? instance_name : "";
        const ModelInfo& info = model_info();
        auto error = [&](const std::string& m) {
            log_to(sink, Status::Error, std::string(fn) + ": " + m);
            return nullptr;
        };
        if (!instance_name || !*instance_name) return error("instanceName is empty");
        const std::string expected = interface_guid(info, version);
        if (!token || expected != token)
            return error(std::string(token_name) + " " + (token ? token : "(null)") + " does not match this FMU's " +
                         expected + " (modelDescription.xml and binary are from different builds)");
        auto in = std::make_unique<Instance>();
        in->version = version;
        in->sink = sink;
        in->info = &info;
        in->token = expected;
        in->category_on.assign(info.log_categories.size(), logging_on);
        in->logging_on = logging_on;
        for (std::size_t i = 0; i < info.variables.size(); ++i) {
            const Variable& v = info.variables[i];
            std::vector<long>& t = index_table(*in, v.type);
            if (t.size() <= v.vr) t.resize(v.vr + 1, -1);
            t[v.vr] = static_cast<long>(i);
        }
        in->slave = create_slave();
        log(*in, Status::OK, fn);
        return register_instance(std::move(in));
    } catch (const std::exception& e) {
        log_to(sink, Status::Fatal, std::string(fn) + ": internal error: " + e.what());
    } catch (...) {
        log_to(sink, Status::Fatal, std::string(fn) + ": internal error");
    }
    return nullptr;
}

void free_instance(void* handle) noexcept {
    std::unique_ptr<Instance> in = unregister_instance(handle);
    if (!in) return;  // not live: nothing to free, and no logger to tell
    log(*in, Status::OK, in->version == FmiVersion::v2 ? "fmi2FreeInstance" : "fmi3FreeInstance");
}

Status set_debug_logging(Instance& in, const char* fn, bool on_flag, std::size_t n, const char* const categories[]) {
    if (n > 0 && !categories) return fail(in, fn, "categories is NULL");
    std::vector<bool> on = in.category_on;
    if (n == 0) {
        on.assign(on.size(), on_flag);
    } else {
        for (std::size_t i = 0; i < n; ++i) {
            const long k = categories[i] ? category_index(in, categories[i]) : -1;
            if (k < 0)
                return fail(in, fn,
                            std::string("unknown log category '") + (categories[i] ? categories[i] : "(null)") + "'");
            on[static_cast<std::size_t>(k)] = on_flag;
        }
    }
    in.category_on = on;
    bool any = false;
    for (bool b : on) any = any || b;
    in.logging_on = any;
    return Status::OK;
}

Status setup_experiment(Instance& in, const char* fn, double start_time, bool stop_defined, double stop_time) {
    if (!std::isfinite(start_time)) return fail(in, fn, "startTime = " + shortest(start_time) + " is not finite");
    if (stop_defined) {
        if (!std::isfinite(stop_time)) return fail(in, fn, "stopTime = " + shortest(stop_time) + " is not finite");
        if (stop_time < start_time)
            return fail(in, fn, "stopTime = " + shortest(stop_time) + " is before startTime = " + shortest(start_time));
    }
    in.start_time = start_time;
    in.time = start_time;
    in.stop_defined = stop_defined;
    in.stop_time = stop_defined ? stop_time : 0.0;
    return Status::OK;
}

Status enter_initialization(Instance& in) {
    in.slave->set_start_time(in.start_time);
    in.state = kInitializationMode;
    return Status::OK;
}

Status exit_initialization(Instance& in, const char* fn) {
    std::string e;
    if (!in.slave->exit_initialization(e)) return fail(in, fn, e);
    in.time = in.start_time;
    in.state = kStepComplete;
    return Status::OK;
}

Status terminate(Instance& in) {
    in.state = kTerminated;
    return Status::OK;
}

Status reset(Instance& in) {
    in.slave->reset();
    in.state = kInstantiated;
    in.stop_defined = false;
    in.start_time = 0.0;
    in.stop_time = 0.0;
    in.time = 0.0;
    return Status::OK;
}

long lookup(const Instance& in, Type type, std::uint32_t vr) {
    if (type == Type::Float64 && in.version != FmiVersion::v2 && vr == in.info->time_vr) return kTimeIndex;
    const std::vector<long>& table = index_table(in, type);
    if (vr >= table.size()) return -1;
    return table[vr];
}

std::string unknown_vr(const char* type, std::uint32_t vr) {
    return std::string("unknown value reference ") + std::to_string(vr) + " (no " + type + " variable has it)";
}

bool check_settable(const Instance& in, const Variable& v, std::string& why) {
    if (v.causality == Causality::output) {
        why = "cannot set output " + v.name;
        return false;
    }
    if (v.causality == Causality::parameter && v.variability == Variability::fixed &&
        !(in.state & (kInstantiated | kInitializationMode))) {
        why = "fixed parameter " + v.name + " cannot be set after initialization (state " +
              state_name(in, in.state) + ")";
        return false;
    }
    return true;
}

Status check_counts(const Instance& in, const char* fn, std::size_t nvr, std::size_t nvalues) {
    if (nvr != nvalues)
        return fail(in, fn, "nValues = " + std::to_string(nvalues) + " differs from nValueReferences = " +
                                std::to_string(nvr) + " (every variable is a scalar)");
    return Status::OK;
}

Status no_variables_of_type(Instance& in, const char* fn, const char* type_name, const std::uint32_t* vr,
                            std::size_t nvr, bool values_null, bool setting) {
    if (nvr == 0) return Status::OK;
    if (!vr || values_null) return fail(in, fn, "vr or value is NULL");
    return fail(in, fn, unknown_vr(type_name, vr[0]) + (setting ? "; nothing was set" : ""));
}

Status do_step(Instance& in, const char* fn, double t_c, double h) {
    if (!std::isfinite(h) || h <= 0.0)
        return fail(in, fn, "communicationStepSize h = " + shortest(h) + " must be finite and > 0");
    if (h > kMaxCommunicationStep)
        return fail(in, fn, "communicationStepSize h = " + shortest(h) + " s exceeds the largest step of " +
                                shortest(kMaxCommunicationStep) + " s (see Step limits in the FMU's documentation/index.html)");
    if (!std::isfinite(t_c))
        return fail(in, fn, "currentCommunicationPoint = " + shortest(t_c) + " is not finite");
    const double tol = 1e-9 * std::fmax(1.0, std::fabs(in.time));
    if (std::fabs(t_c - in.time) > tol)
        return fail(in, fn, "currentCommunicationPoint = " + shortest(t_c) + " s does not match the FMU time " +
                                shortest(in.time) + " s (tolerance " + shortest(tol) + " s)");
    const double t_end = t_c + h;
    if (!(t_end > t_c))
        return fail(in, fn, "communicationStepSize h = " + shortest(h) + " s is too small to advance the time t = " +
                                shortest(t_c) + " s in double precision");
    if (in.stop_defined && t_end > in.stop_time + 1e-9 * std::fmax(1.0, std::fabs(in.stop_time)))
        return fail(in, fn, "the step would end at " + shortest(t_end) + " s, beyond stopTime = " +
                                shortest(in.stop_time) + " s");
    const double h_sub = in.slave->max_substep();
    if (!(h_sub >= kMinSubstep && h_sub <= kMaxSubstep))  // validated at initialization; kept as a guard
        return fail(in, fn, "the sub-step h_max = " + shortest(h_sub) + " s lies outside [" + shortest(kMinSubstep) +
                                ", " + shortest(kMaxSubstep) + "] s");
    const double n = substeps_needed(h, h_sub);
    if (n > static_cast<double>(kMaxSubsteps))
        return fail(in, fn, "communicationStepSize h = " + shortest(h) + " s needs " + integer(n) +
                                " sub-steps of h_max = " + shortest(h_sub) + " s, more than the limit of " +
                                std::to_string(kMaxSubsteps) + " per call; split the step or raise h_max");
    std::string e;
    if (!in.slave->do_step(t_c, h, static_cast<long>(n), e)) return fail(in, fn, e);
    in.time = t_end;
    return Status::OK;
}

Status get_state(Instance& in, const char* fn, void** state) {
    if (!state) return fail(in, fn, "FMUstate is NULL");
    StoredState* st = nullptr;
    if (*state) {
        st = owned_state(in, *state);
        if (!st) return fail(in, fn, "*FMUstate is not NULL and not a state of this instance");
    }
    store_blob(in, st, serialize(in), state);
    return Status::OK;
}

Status set_state(Instance& in, const char* fn, void* state) {
    StoredState* st = owned_state(in, state);
    if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
    GenericState g{};
    std::string why;
    if (!check_blob(in, st->blob.data(), st->blob.size(), g, why)) return fail(in, fn, why);
    apply_blob(in, st->blob.data(), st->blob.size(), g);
    return Status::OK;
}

Status free_state(Instance& in, const char* fn, void** state) {
    if (!state) return fail(in, fn, "FMUstate is NULL");
    if (!*state) return Status::OK;
    StoredState* st = owned_state(in, *state);
    if (!st) return fail(in, fn, "*FMUstate is not a state of this instance");
    in.states.erase(st);
    st->tag = 0;
    delete st;
    *state = nullptr;
    return Status::OK;
}

Status serialized_state_size(Instance& in, const char* fn, void* state, std::size_t* size) {
    StoredState* st = owned_state(in, state);
    if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
    if (!size) return fail(in, fn, "size is NULL");
    *size = st->blob.size();
    return Status::OK;
}

Status serialize_state(Instance& in, const char* fn, void* state, unsigned char* out, std::size_t size) {
    StoredState* st = owned_state(in, state);
    if (!st) return fail(in, fn, "FMUstate is NULL or not a state of this instance");
    if (!out) return fail(in, fn, "serializedState is NULL");
    if (size < st->blob.size())
        return fail(in, fn, "buffer of " + std::to_string(size) + " bytes is smaller than the state (" +
                                std::to_string(st->blob.size()) + " bytes, see the serialized state size)");
    std::memcpy(out, st->blob.data(), st->blob.size());
    return Status::OK;
}

Status deserialize_state(Instance& in, const char* fn, const unsigned char* bytes, std::size_t size, void** state) {
    if (!bytes) return fail(in, fn, "serializedState is NULL");
    if (!state) return fail(in, fn, "FMUstate is NULL");
    StoredState* st = nullptr;
    if (*state) {
        st = owned_state(in, *state);
        if (!st) return fail(in, fn, "*FMUstate is not NULL and not a state of this instance");
    }
    GenericState g{};
    std::string why;
    if (!check_blob(in, bytes, size, g, why)) return fail(in, fn, "state refused: " + why);
    store_blob(in, st, std::vector<unsigned char>(bytes, bytes + size), state);
    return Status::OK;
}

}  // namespace fmicore

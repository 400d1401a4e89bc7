// A line protocol over stdin/stdout that drives an FMU library: the Python test harness
// (tests/fmu/fmi_wire.py, class WireSlave) speaks it, so the Python-level FMU tests (the seeded
// fuzz of fuzz_probe.py) run against a binary Python cannot load, such as the aarch64-linux library
// under qemu-aarch64. Cross-compile it for the library's platform and run it there.
// Usage: fmi_wire 2|3 LIBRARY
//
// Requests, one per line, numbers as decimal integers or the 16 hex digits of a double's IEEE-754
// bits, strings and byte blobs as hex, "-" for an empty one:
//   I id name token logging      instantiate (Co-Simulation; FMI 2.0 with calloc/free)  -> = 1|0
//   X id start has_stop stop     FMI 2.0: fmi2SetupExperiment; FMI 3.0: kept for E      -> = status
//   E id | Q id | T id | R id    enter / exit initialization, terminate, reset          -> = status
//   F id                         free the instance                                      -> = 0
//   K id                         free the instance, keep its (now stale) handle for W   -> = 0
//   H id                         the instance's handle as a hex number                  -> = handle
//   W id handle                  call through this handle from now on (stale or foreign)-> = 0
//   S id n vr... value...        set Float64/Real                                       -> = status
//   B id n vr... 0|1...          set Boolean                                            -> = status
//   G id n vr...                 get Float64/Real                            -> = status value...
//   D id t h                     do step                                                -> = status
//   P id                         get, serialize and free the FMU state     -> = status blob|-
//   U id blob                    deserialize, set and free an FMU state                 -> = status
// Every message the instance logs during a request comes first, one line each:
//   L status category message    (FMI 2.0 messages formatted as an importer's printf would)
#include <fmi2FunctionTypes.h>
#include <fmi3FunctionTypes.h>

#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "harness_common.hpp"
#include "harness_loader.hpp"

namespace {

std::vector<std::string> g_logs;  // "L ..." lines of the request being served

std::string hex(const void* data, std::size_t n) {
    if (n == 0) return "-";
    static const char digits[] = "0123456789abcdef";
    const auto* p = static_cast<const unsigned char*>(data);
    std::string s(2 * n, '0');
    for (std::size_t i = 0; i < n; ++i) {
        s[2 * i] = digits[p[i] >> 4];
        s[2 * i + 1] = digits[p[i] & 15];
    }
    return s;
}

std::string hex(const std::string& s) { return hex(s.data(), s.size()); }

std::vector<unsigned char> unhex(const std::string& s) {
    std::vector<unsigned char> out;
    if (s == "-") return out;
    for (std::size_t i = 0; i + 1 < s.size(); i += 2) out.push_back(static_cast<unsigned char>(std::stoul(s.substr(i, 2), nullptr, 16)));
    return out;
}

std::string unhex_string(const std::string& s) {
    const std::vector<unsigned char> b = unhex(s);
    return std::string(b.begin(), b.end());
}

std::string bits_hex(double x) {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(harness::bits(x)));
    return buf;
}

void log_line(int status, const char* category, const char* message) {
    g_logs.push_back("L " + std::to_string(status) + " " + hex(std::string(category ? category : "")) + " " +
                     hex(std::string(message ? message : "")));
}

void logger2(fmi2ComponentEnvironment, fmi2String, fmi2Status status, fmi2String category, fmi2String message, ...) {
    char buf[4096];
    va_list args;
    va_start(args, message);
    std::vsnprintf(buf, sizeof buf, message ? message : "", args);
    va_end(args);
    log_line(status, category, buf);
}

void logger3(fmi3InstanceEnvironment, fmi3Status status, fmi3String category, fmi3String message) {
    log_line(status, category, message);
}

// The calls a request makes, behind one interface for both FMI versions.
struct Driver {
    std::map<int, void*> c;  // fmi2Component and fmi3Instance are both void*
    virtual ~Driver() = default;
    virtual bool instantiate(int id, const std::string& name, const std::string& token, bool logging) = 0;
    virtual int setup(int id, double start, bool has_stop, double stop) = 0;
    virtual int enter(int id) = 0;
    virtual int exit(int id) = 0;
    virtual int terminate(int id) = 0;
    virtual int reset(int id) = 0;
    virtual void free_instance(int id) = 0;  // FreeInstance if the handle is set; the handle is cleared
    void free(int id) {
        free_instance(id);
        c.erase(id);
    }
    virtual int set_real(int id, const std::vector<std::uint32_t>& vr, const std::vector<double>& v) = 0;
    virtual int set_bool(int id, const std::vector<std::uint32_t>& vr, const std::vector<int>& v) = 0;
    virtual int get_real(int id, const std::vector<std::uint32_t>& vr, std::vector<double>& v) = 0;
    virtual int step(int id, double t, double h) = 0;
    virtual int snapshot(int id, std::vector<char>& blob) = 0;
    virtual int restore(int id, const std::vector<unsigned char>& blob) = 0;
};

template <class T>
T load(harness::Library lib, const char* name) {
    T f = reinterpret_cast<T>(harness::find_symbol(lib, name));
    if (!f) {
        std::fprintf(stderr, "missing export %s\n", name);
        std::exit(1);
    }
    return f;
}

struct Driver2 final : Driver {
#define FMI2_WIRE(X)                                                                                      \
    X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) \
    X(Terminate) X(Reset) X(SetReal) X(SetBoolean) X(GetReal) X(DoStep) X(GetFMUstate) X(SetFMUstate)     \
    X(FreeFMUstate) X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate)
#define DECL(n) fmi2##n##TYPE* n;
    FMI2_WIRE(DECL)
#undef DECL
    fmi2CallbackFunctions callbacks{logger2, std::calloc, std::free, nullptr, nullptr};

    explicit Driver2(harness::Library lib) {
#define LOAD(n) n = load<fmi2##n##TYPE*>(lib, "fmi2" #n);
        FMI2_WIRE(LOAD)
#undef LOAD
    }
    bool instantiate(int id, const std::string& name, const std::string& token, bool logging) override {
        c[id] = Instantiate(name.c_str(), fmi2CoSimulation, token.c_str(), "", &callbacks, fmi2False,
                            logging ? fmi2True : fmi2False);
        return c[id] != nullptr;
    }
    int setup(int id, double start, bool has_stop, double stop) override {
        return SetupExperiment(c[id], fmi2False, 0.0, start, has_stop ? fmi2True : fmi2False, stop);
    }
    int enter(int id) override { return EnterInitializationMode(c[id]); }
    int exit(int id) override { return ExitInitializationMode(c[id]); }
    int terminate(int id) override { return Terminate(c[id]); }
    int reset(int id) override { return Reset(c[id]); }
    void free_instance(int id) override {
        if (c[id]) FreeInstance(c[id]);
        c[id] = nullptr;
    }
    int set_real(int id, const std::vector<std::uint32_t>& vr, const std::vector<double>& v) override {
        return SetReal(c[id], vr.data(), vr.size(), v.data());
    }
    int set_bool(int id, const std::vector<std::uint32_t>& vr, const std::vector<int>& v) override {
        return SetBoolean(c[id], vr.data(), vr.size(), v.data());
    }
    int get_real(int id, const std::vector<std::uint32_t>& vr, std::vector<double>& v) override {
        v.assign(vr.size(), 0.0);
        return GetReal(c[id], vr.data(), vr.size(), v.data());
    }
    int step(int id, double t, double h) override { return DoStep(c[id], t, h, fmi2True); }
    int snapshot(int id, std::vector<char>& blob) override {
        fmi2FMUstate s = nullptr;
        int status = GetFMUstate(c[id], &s);
        if (status != fmi2OK) return status;
        std::size_t size = 0;
        status = SerializedFMUstateSize(c[id], s, &size);
        if (status == fmi2OK) {
            blob.assign(size, 0);
            status = SerializeFMUstate(c[id], s, blob.data(), size);
        }
        FreeFMUstate(c[id], &s);
        return status;
    }
    int restore(int id, const std::vector<unsigned char>& blob) override {
        fmi2FMUstate s = nullptr;
        int status = DeSerializeFMUstate(c[id], reinterpret_cast<const fmi2Byte*>(blob.data()), blob.size(), &s);
        if (status != fmi2OK) return status;
        status = SetFMUstate(c[id], s);
        FreeFMUstate(c[id], &s);
        return status;
    }
};

struct Driver3 final : Driver {
#define FMI3_WIRE(X)                                                                                          \
    X(InstantiateCoSimulation) X(FreeInstance) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) \
    X(Reset) X(SetFloat64) X(SetBoolean) X(GetFloat64) X(DoStep) X(GetFMUState) X(SetFMUState) X(FreeFMUState)  \
    X(SerializedFMUStateSize) X(SerializeFMUState) X(DeserializeFMUState)
#define DECL(n) fmi3##n##TYPE* n;
    FMI3_WIRE(DECL)
#undef DECL
    struct Experiment {
        double start = 0.0, stop = 0.0;
        bool has_stop = false;
    };
    std::map<int, Experiment> experiment;

    explicit Driver3(harness::Library lib) {
#define LOAD(n) n = load<fmi3##n##TYPE*>(lib, "fmi3" #n);
        FMI3_WIRE(LOAD)
#undef LOAD
    }
    bool instantiate(int id, const std::string& name, const std::string& token, bool logging) override {
        c[id] = InstantiateCoSimulation(name.c_str(), token.c_str(), "", fmi3False, logging ? fmi3True : fmi3False,
                                        fmi3False, fmi3False, nullptr, 0, nullptr, logger3, nullptr);
        return c[id] != nullptr;
    }
    int setup(int id, double start, bool has_stop, double stop) override {
        experiment[id] = {start, stop, has_stop};
        return fmi3OK;
    }
    int enter(int id) override {
        const Experiment& e = experiment[id];
        return EnterInitializationMode(c[id], fmi3False, 0.0, e.start, e.has_stop ? fmi3True : fmi3False, e.stop);
    }
    int exit(int id) override { return ExitInitializationMode(c[id]); }
    int terminate(int id) override { return Terminate(c[id]); }
    int reset(int id) override { return Reset(c[id]); }
    void free_instance(int id) override {
        if (c[id]) FreeInstance(c[id]);
        c[id] = nullptr;
    }
    int set_real(int id, const std::vector<std::uint32_t>& vr, const std::vector<double>& v) override {
        return SetFloat64(c[id], vr.data(), vr.size(), v.data(), v.size());
    }
    int set_bool(int id, const std::vector<std::uint32_t>& vr, const std::vector<int>& v) override {
        std::unique_ptr<fmi3Boolean[]> b(new fmi3Boolean[v.size() + 1]);  // fmi3Boolean is bool
        for (std::size_t i = 0; i < v.size(); ++i) b[i] = v[i] != 0;
        return SetBoolean(c[id], vr.data(), vr.size(), b.get(), v.size());
    }
    int get_real(int id, const std::vector<std::uint32_t>& vr, std::vector<double>& v) override {
        v.assign(vr.size(), 0.0);
        return GetFloat64(c[id], vr.data(), vr.size(), v.data(), v.size());
    }
    int step(int id, double t, double h) override {
        fmi3Boolean event = fmi3False, terminate_sim = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        return DoStep(c[id], t, h, fmi3True, &event, &terminate_sim, &early, &last);
    }
    int snapshot(int id, std::vector<char>& blob) override {
        fmi3FMUState s = nullptr;
        int status = GetFMUState(c[id], &s);
        if (status != fmi3OK) return status;
        std::size_t size = 0;
        status = SerializedFMUStateSize(c[id], s, &size);
        if (status == fmi3OK) {
            blob.assign(size, 0);
            status = SerializeFMUState(c[id], s, reinterpret_cast<fmi3Byte*>(blob.data()), size);
        }
        FreeFMUState(c[id], &s);
        return status;
    }
    int restore(int id, const std::vector<unsigned char>& blob) override {
        fmi3FMUState s = nullptr;
        int status = DeserializeFMUState(c[id], blob.data(), blob.size(), &s);
        if (status != fmi3OK) return status;
        status = SetFMUState(c[id], s);
        FreeFMUState(c[id], &s);
        return status;
    }
};

std::vector<std::uint32_t> read_refs(std::istringstream& in, std::size_t n) {
    std::vector<std::uint32_t> vr(n);
    for (auto& r : vr) in >> r;
    return vr;
}

// One request -> the reply after "= ".
std::string serve(Driver& d, const std::string& line) {
    std::istringstream in(line);
    char op = 0;
    int id = 0;
    in >> op >> id;
    std::string a, b;
    std::size_t n = 0;
    switch (op) {
        case 'I': {
            int logging = 0;
            in >> a >> b >> logging;
            return d.instantiate(id, unhex_string(a), unhex_string(b), logging != 0) ? "1" : "0";
        }
        case 'X': {
            int has_stop = 0;
            in >> a >> has_stop >> b;
            return std::to_string(d.setup(id, harness::from_bits(a), has_stop != 0, harness::from_bits(b)));
        }
        case 'E': return std::to_string(d.enter(id));
        case 'Q': return std::to_string(d.exit(id));
        case 'T': return std::to_string(d.terminate(id));
        case 'R': return std::to_string(d.reset(id));
        case 'F': d.free(id); return "0";
        case 'K': d.free_instance(id); return "0";
        case 'H': {
            char buf[2 * sizeof(std::uintptr_t) + 1];
            std::snprintf(buf, sizeof buf, "%llx", static_cast<unsigned long long>(reinterpret_cast<std::uintptr_t>(d.c[id])));
            return buf;
        }
        case 'W': {
            in >> a;
            d.c[id] = reinterpret_cast<void*>(static_cast<std::uintptr_t>(std::stoull(a, nullptr, 16)));
            return "0";
        }
        case 'S': {
            in >> n;
            const auto vr = read_refs(in, n);
            std::vector<double> v(n);
            for (auto& x : v) {
                in >> a;
                x = harness::from_bits(a);
            }
            return std::to_string(d.set_real(id, vr, v));
        }
        case 'B': {
            in >> n;
            const auto vr = read_refs(in, n);
            std::vector<int> v(n);
            for (auto& x : v) in >> x;
            return std::to_string(d.set_bool(id, vr, v));
        }
        case 'G': {
            in >> n;
            const auto vr = read_refs(in, n);
            std::vector<double> v;
            std::string reply = std::to_string(d.get_real(id, vr, v));
            for (double x : v) reply += " " + bits_hex(x);
            return reply;
        }
        case 'D': {
            in >> a >> b;
            return std::to_string(d.step(id, harness::from_bits(a), harness::from_bits(b)));
        }
        case 'P': {
            std::vector<char> blob;
            const int status = d.snapshot(id, blob);
            return std::to_string(status) + " " + (status == 0 ? hex(blob.data(), blob.size()) : std::string("-"));
        }
        case 'U': {
            in >> a;
            return std::to_string(d.restore(id, unhex(a)));
        }
        default: return "9 unknown request";
    }
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3 || (std::string(argv[1]) != "2" && std::string(argv[1]) != "3")) {
        std::fprintf(stderr, "usage: %s 2|3 LIBRARY\n", argv[0]);
        return 2;
    }
    harness::Library lib = harness::open_library(argv[2]);
    if (!lib) {
        std::fprintf(stderr, "cannot load %s (%s)\n", argv[2], harness::load_error().c_str());
        return 2;
    }
    {
        std::unique_ptr<Driver> d;
        if (std::string(argv[1]) == "2") d = std::make_unique<Driver2>(lib);
        else d = std::make_unique<Driver3>(lib);
        std::string line;
        while (std::getline(std::cin, line)) {
            if (line.empty()) continue;
            g_logs.clear();
            const std::string reply = serve(*d, line);
            for (const std::string& l : g_logs) std::cout << l << '\n';
            std::cout << "= " << reply << std::endl;
        }
    }
    harness::close_library(lib);
    return 0;
}

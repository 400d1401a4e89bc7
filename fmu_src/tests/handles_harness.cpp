// Native harness of the handle contract every FMU of the project keeps (the registry of live
// instances, fmicore/registry.*), for any model and either FMI version: it needs nothing of the
// model but its library and modelDescription.xml (GUID or instantiationToken, fmiVersion), and
// steps instances with their start values.
//   - Calls through a freed handle, a second free, calls through handles that were never an
//     instance (harness::for_foreign_handles): Error (FreeInstance: nothing), no log line, no
//     memory touched (ASan).
//   - A stale handle never reaches or frees an instance made after the free, which never gets
//     the freed handle back.
//   - Instances live, step and die in four threads at once, each thread calling through its own
//     freed handles (harness::run_threads).
// The plant's own harnesses (harness.cpp, harness_fmi3.cpp) check the same for it among all
// their other checks; this one runs on the controller and the mission (ctest handles_<model>,
// under ASan from tests/fmu/test_native.py).
// Usage: handles_harness LIBRARY MODEL_DESCRIPTION.xml
#include <fmi2FunctionTypes.h>
#include <fmi3FunctionTypes.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

#include "harness_common.hpp"
#include "harness_loader.hpp"

namespace {

std::atomic<int> g_logged{0};

void logger2(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) { ++g_logged; }
void logger3(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String) { ++g_logged; }
void quiet2(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) {}

// What one FMI version's library offers this harness: make and initialize an instance, step it,
// free it, and every kind of call through a handle that must be dead.
struct Fmu {
    virtual ~Fmu() = default;
    /// An initialized instance (nullptr if that failed); quiet: a logger that counts nothing.
    virtual void* ready(bool quiet) = 0;
    virtual bool step(void* c, double t, double h) = 0;
    virtual void free_instance(void* c) = 0;
    /// How many calls through c did not return Error (then a second free).
    virtual int not_refused(void* c) = 0;
};

template <class T>
T sym(harness::Library lib, const char* name) {
    T f = reinterpret_cast<T>(harness::find_symbol(lib, name));
    if (!f) {
        std::fprintf(stderr, "the library lacks %s\n", name);
        std::exit(2);
    }
    return f;
}

struct Fmu2 final : Fmu {
    explicit Fmu2(harness::Library lib, std::string guid_) : guid(std::move(guid_)) {
        instantiate = sym<fmi2InstantiateTYPE*>(lib, "fmi2Instantiate");
        free_ = sym<fmi2FreeInstanceTYPE*>(lib, "fmi2FreeInstance");
        setup = sym<fmi2SetupExperimentTYPE*>(lib, "fmi2SetupExperiment");
        enter = sym<fmi2EnterInitializationModeTYPE*>(lib, "fmi2EnterInitializationMode");
        exit_ = sym<fmi2ExitInitializationModeTYPE*>(lib, "fmi2ExitInitializationMode");
        terminate = sym<fmi2TerminateTYPE*>(lib, "fmi2Terminate");
        reset = sym<fmi2ResetTYPE*>(lib, "fmi2Reset");
        get_real = sym<fmi2GetRealTYPE*>(lib, "fmi2GetReal");
        set_real = sym<fmi2SetRealTYPE*>(lib, "fmi2SetReal");
        get_integer = sym<fmi2GetIntegerTYPE*>(lib, "fmi2GetInteger");
        set_string = sym<fmi2SetStringTYPE*>(lib, "fmi2SetString");
        do_step = sym<fmi2DoStepTYPE*>(lib, "fmi2DoStep");
        get_state = sym<fmi2GetFMUstateTYPE*>(lib, "fmi2GetFMUstate");
        set_state = sym<fmi2SetFMUstateTYPE*>(lib, "fmi2SetFMUstate");
        deserialize = sym<fmi2DeSerializeFMUstateTYPE*>(lib, "fmi2DeSerializeFMUstate");
        status = sym<fmi2GetRealStatusTYPE*>(lib, "fmi2GetRealStatus");
    }
    void* ready(bool quiet) override {
        static const fmi2CallbackFunctions counting = {logger2, nullptr, nullptr, nullptr, nullptr};
        static const fmi2CallbackFunctions silent = {quiet2, nullptr, nullptr, nullptr, nullptr};
        fmi2Component c = instantiate("h", fmi2CoSimulation, guid.c_str(), "", quiet ? &silent : &counting, fmi2False,
                                      fmi2False);
        if (!c) return nullptr;
        if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || enter(c) != fmi2OK || exit_(c) != fmi2OK) {
            free_(c);
            return nullptr;
        }
        return c;
    }
    bool step(void* c, double t, double h) override { return do_step(c, t, h, fmi2True) == fmi2OK; }
    void free_instance(void* c) override { free_(c); }
    int not_refused(void* c) override {
        fmi2ValueReference vr = 0;
        double v = 0.0;
        fmi2Integer i = 0;
        fmi2String text = "pd";
        fmi2FMUstate s = nullptr;
        fmi2Byte byte = 0;
        const fmi2Status st[] = {setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), enter(c), exit_(c), terminate(c),
                                 reset(c), get_real(c, &vr, 1, &v), set_real(c, &vr, 1, &v),
                                 get_integer(c, &vr, 1, &i), set_string(c, &vr, 1, &text),
                                 do_step(c, 0.0, 0.01, fmi2True), get_state(c, &s), set_state(c, s),
                                 deserialize(c, &byte, 1, &s), status(c, fmi2LastSuccessfulTime, &v)};
        int n = 0;
        for (fmi2Status x : st) n += x != fmi2Error;
        free_(c);  // a second free: ignored
        return n;
    }
    std::string guid;
    fmi2InstantiateTYPE* instantiate;
    fmi2FreeInstanceTYPE* free_;
    fmi2SetupExperimentTYPE* setup;
    fmi2EnterInitializationModeTYPE* enter;
    fmi2ExitInitializationModeTYPE* exit_;
    fmi2TerminateTYPE* terminate;
    fmi2ResetTYPE* reset;
    fmi2GetRealTYPE* get_real;
    fmi2SetRealTYPE* set_real;
    fmi2GetIntegerTYPE* get_integer;
    fmi2SetStringTYPE* set_string;
    fmi2DoStepTYPE* do_step;
    fmi2GetFMUstateTYPE* get_state;
    fmi2SetFMUstateTYPE* set_state;
    fmi2DeSerializeFMUstateTYPE* deserialize;
    fmi2GetRealStatusTYPE* status;
};

struct Fmu3 final : Fmu {
    explicit Fmu3(harness::Library lib, std::string token_) : token(std::move(token_)) {
        instantiate = sym<fmi3InstantiateCoSimulationTYPE*>(lib, "fmi3InstantiateCoSimulation");
        free_ = sym<fmi3FreeInstanceTYPE*>(lib, "fmi3FreeInstance");
        enter = sym<fmi3EnterInitializationModeTYPE*>(lib, "fmi3EnterInitializationMode");
        exit_ = sym<fmi3ExitInitializationModeTYPE*>(lib, "fmi3ExitInitializationMode");
        terminate = sym<fmi3TerminateTYPE*>(lib, "fmi3Terminate");
        reset = sym<fmi3ResetTYPE*>(lib, "fmi3Reset");
        get_real = sym<fmi3GetFloat64TYPE*>(lib, "fmi3GetFloat64");
        set_real = sym<fmi3SetFloat64TYPE*>(lib, "fmi3SetFloat64");
        get_integer = sym<fmi3GetInt32TYPE*>(lib, "fmi3GetInt32");
        set_string = sym<fmi3SetStringTYPE*>(lib, "fmi3SetString");
        do_step = sym<fmi3DoStepTYPE*>(lib, "fmi3DoStep");
        get_state = sym<fmi3GetFMUStateTYPE*>(lib, "fmi3GetFMUState");
        set_state = sym<fmi3SetFMUStateTYPE*>(lib, "fmi3SetFMUState");
        deserialize = sym<fmi3DeserializeFMUStateTYPE*>(lib, "fmi3DeserializeFMUState");
    }
    void* ready(bool quiet) override {
        fmi3Instance c = instantiate("h", token.c_str(), nullptr, fmi3False, fmi3False, fmi3False, fmi3False, nullptr,
                                     0, nullptr, quiet ? nullptr : logger3, nullptr);
        if (!c) return nullptr;
        if (enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK || exit_(c) != fmi3OK) {
            free_(c);
            return nullptr;
        }
        return c;
    }
    bool step(void* c, double t, double h) override {
        fmi3Boolean event = fmi3False, terminate_ = fmi3False, early = fmi3False;
        double last = 0.0;
        return do_step(c, t, h, fmi3True, &event, &terminate_, &early, &last) == fmi3OK;
    }
    void free_instance(void* c) override { free_(c); }
    int not_refused(void* c) override {
        fmi3ValueReference vr = 0;
        double v = 0.0;
        fmi3Int32 i = 0;
        fmi3String text = "pd";
        fmi3FMUState s = nullptr;
        fmi3Byte byte = 0;
        fmi3Boolean event = fmi3False, terminate_ = fmi3False, early = fmi3False;
        const fmi3Status st[] = {enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), exit_(c), terminate(c), reset(c),
                                 get_real(c, &vr, 1, &v, 1), set_real(c, &vr, 1, &v, 1),
                                 get_integer(c, &vr, 1, &i, 1), set_string(c, &vr, 1, &text, 1),
                                 do_step(c, 0.0, 0.01, fmi3True, &event, &terminate_, &early, &v),
                                 get_state(c, &s), set_state(c, s), deserialize(c, &byte, 1, &s)};
        int n = 0;
        for (fmi3Status x : st) n += x != fmi3Error;
        free_(c);  // a second free: ignored
        return n;
    }
    std::string token;
    fmi3InstantiateCoSimulationTYPE* instantiate;
    fmi3FreeInstanceTYPE* free_;
    fmi3EnterInitializationModeTYPE* enter;
    fmi3ExitInitializationModeTYPE* exit_;
    fmi3TerminateTYPE* terminate;
    fmi3ResetTYPE* reset;
    fmi3GetFloat64TYPE* get_real;
    fmi3SetFloat64TYPE* set_real;
    fmi3GetInt32TYPE* get_integer;
    fmi3SetStringTYPE* set_string;
    fmi3DoStepTYPE* do_step;
    fmi3GetFMUStateTYPE* get_state;
    fmi3SetFMUStateTYPE* set_state;
    fmi3DeserializeFMUStateTYPE* deserialize;
};

Fmu* fmu = nullptr;

void expect_dead(void* c, const char* what) {
    const int logged = g_logged;
    const int n = fmu->not_refused(c);
    HCHECK(n == 0, "%s: %d calls did not return Error", what, n);
    HCHECK(g_logged == logged, "%s: %d log lines through a dead handle", what, g_logged - logged);
}

bool run(void* c, int steps) {
    bool ok = true;
    for (int k = 0; k < steps; ++k) ok = ok && fmu->step(c, 0.01 * k, 0.01);
    return ok;
}

void test_freed_and_foreign_handles() {
    void* a = fmu->ready(false);
    HCHECK(a && run(a, 5), "a first instance steps");
    fmu->free_instance(a);
    expect_dead(a, "after FreeInstance");
    // another instance made in between (the allocator would give it the freed memory): the stale
    // handle neither reaches nor frees it
    void* b = fmu->ready(false);
    HCHECK(b && b != a, "a freed handle was handed out again");
    expect_dead(a, "stale handle with a new instance live");
    HCHECK(b && run(b, 5), "the new instance was disturbed by the stale calls");
    fmu->free_instance(b);
    expect_dead(b, "second instance freed");
    harness::for_foreign_handles(expect_dead);
}

void test_threads() {
    const int bad = harness::run_threads<void*>(
        4, 100,
        [](int, void*& c) {
            c = fmu->ready(true);
            if (!c) return 1;
            const int n = run(c, 10) ? 0 : 1;
            fmu->free_instance(c);
            return n;
        },
        [](void* stale) {
            const bool refused = !fmu->step(stale, 0.1, 0.01);
            fmu->free_instance(stale);
            return refused;
        });
    HCHECK(bad == 0, "%d unexpected statuses in 4 threads", bad);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s LIBRARY MODEL_DESCRIPTION.xml\n", argv[0]);
        return 2;
    }
    harness::Library lib = harness::open_library(argv[1]);
    if (!lib) {
        std::fprintf(stderr, "cannot load %s: %s\n", argv[1], harness::load_error().c_str());
        return 2;
    }
    const bool fmi3 = harness::read_attribute(argv[2], "fmiVersion").rfind("3.", 0) == 0;
    Fmu2* f2 = fmi3 ? nullptr : new Fmu2(lib, harness::read_attribute(argv[2], "guid"));
    Fmu3* f3 = fmi3 ? new Fmu3(lib, harness::read_attribute(argv[2], "instantiationToken")) : nullptr;
    fmu = fmi3 ? static_cast<Fmu*>(f3) : static_cast<Fmu*>(f2);
    static const harness::Test tests[] = {{"freed_and_foreign_handles", test_freed_and_foreign_handles},
                                          {"threads", test_threads}};
    const int rc = harness::run_all(tests);
    delete f2;
    delete f3;
    harness::close_library(lib);
    return rc;
}

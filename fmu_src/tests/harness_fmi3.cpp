// Native harness of the FMI 3.0 twin: loads its AUV6DOF.so (dlopen) or, cross-compiled and run under
// wine, its AUV6DOF.dll (LoadLibrary; harness_loader.hpp), loads all 75
// functions of fmi3Functions.h and drives the Co-Simulation API: a normal run, the state machine,
// every bad call of plant.md section 4 (fmi3Error, instance unchanged), the step limits, the
// unsupported functions, FMU states with blob corruption, and 1000 instantiate/free cycles.
// Built and run under ASan/UBSan with -DAUV_SANITIZE=ON.
// Usage: fmi3_harness LIBRARY modelDescription.xml                     the checks
//        fmi3_harness LIBRARY modelDescription.xml --schedule IN OUT   the agreement run of
//          harness_common.hpp (inputs and step sizes from IN, the 18 outputs bit-exact to OUT)
#include <fmi3Functions.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "harness_common.hpp"
#include "harness_loader.hpp"

namespace {

using harness::contains;

std::string g_last;  // last logged message
int g_logged = 0;

void logger(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String message) {
    g_last = message ? message : "";
    ++g_logged;
}

#define FMI3_FUNCS(X)                                                                                           \
    X(GetVersion) X(SetDebugLogging) X(InstantiateModelExchange) X(InstantiateCoSimulation)                       \
    X(InstantiateScheduledExecution) X(FreeInstance) X(EnterInitializationMode) X(ExitInitializationMode)         \
    X(EnterEventMode) X(Terminate) X(Reset) X(GetFloat32) X(GetFloat64) X(GetInt8) X(GetUInt8) X(GetInt16)        \
    X(GetUInt16) X(GetInt32) X(GetUInt32) X(GetInt64) X(GetUInt64) X(GetBoolean) X(GetString) X(GetBinary)         \
    X(GetClock) X(SetFloat32) X(SetFloat64) X(SetInt8) X(SetUInt8) X(SetInt16) X(SetUInt16) X(SetInt32)           \
    X(SetUInt32) X(SetInt64) X(SetUInt64) X(SetBoolean) X(SetString) X(SetBinary) X(SetClock)                     \
    X(GetNumberOfVariableDependencies) X(GetVariableDependencies) X(GetFMUState) X(SetFMUState) X(FreeFMUState)  \
    X(SerializedFMUStateSize) X(SerializeFMUState) X(DeserializeFMUState) X(GetDirectionalDerivative)            \
    X(GetAdjointDerivative) X(EnterConfigurationMode) X(ExitConfigurationMode) X(GetIntervalDecimal)             \
    X(GetIntervalFraction) X(GetShiftDecimal) X(GetShiftFraction) X(SetIntervalDecimal) X(SetIntervalFraction)   \
    X(SetShiftDecimal) X(SetShiftFraction) X(EvaluateDiscreteStates) X(UpdateDiscreteStates)                     \
    X(EnterContinuousTimeMode) X(CompletedIntegratorStep) X(SetTime) X(SetContinuousStates)                      \
    X(GetContinuousStateDerivatives) X(GetEventIndicators) X(GetContinuousStates)                                \
    X(GetNominalsOfContinuousStates) X(GetNumberOfEventIndicators) X(GetNumberOfContinuousStates)                \
    X(EnterStepMode) X(GetOutputDerivatives) X(DoStep) X(ActivateModelPartition)

struct Api {
    harness::Library lib = nullptr;
#define DECL(n) fmi3##n##TYPE* n = nullptr;
    FMI3_FUNCS(DECL)
#undef DECL
};

Api api;
std::string token;

// value references, read from modelDescription.xml in main()
harness::ValueReferences V;
fmi3ValueReference kTauX, kEtaX, kNuU, kNuDotU, kM, kHMax, kMunk, kTime;

void load_value_references(const char* xml) {
    V.load(xml);
    kTauX = V("tau.X"), kEtaX = V("eta.x"), kNuU = V("nu.u"), kNuDotU = V("nu_dot.u"), kM = V("m");
    kHMax = V("h_max"), kMunk = V("munk"), kTime = V("time");
}

fmi3Instance make(const char* name = "h", const char* tok = nullptr) {
    return api.InstantiateCoSimulation(name, tok ? tok : token.c_str(), nullptr, false, false, false, false, nullptr,
                                       0, nullptr, logger, nullptr);
}

fmi3Instance ready(double start = 0.0, bool stop = false, double stop_time = 0.0) {
    fmi3Instance c = make();
    if (!c) return nullptr;
    if (api.EnterInitializationMode(c, false, 0.0, start, stop, stop_time) != fmi3OK) return c;
    api.ExitInitializationMode(c);
    return c;
}

double get1(fmi3Instance c, fmi3ValueReference vr) {
    double v = NAN;
    api.GetFloat64(c, &vr, 1, &v, 1);
    return v;
}

// every Float64 variable of the XML, the independent time included
std::vector<double> all_reals(fmi3Instance c) {
    const std::vector<fmi3ValueReference> vr = V.of_tag("Float64");
    std::vector<double> v(vr.size());
    api.GetFloat64(c, vr.data(), vr.size(), v.data(), v.size());
    return v;
}

struct StepOut {
    fmi3Boolean event = true, terminate = true, early = true;
    double last = NAN;
};

fmi3Status step(fmi3Instance c, double t, double h, StepOut* o = nullptr) {
    StepOut local;
    StepOut& s = o ? *o : local;
    return api.DoStep(c, t, h, true, &s.event, &s.terminate, &s.early, &s.last);
}

void expect_error(fmi3Status s, const char* what, const std::string& must_contain) {
    HCHECK(s == fmi3Error, "%s returned %d", what, static_cast<int>(s));
    HCHECK(contains(g_last, must_contain), "%s: log '%s' lacks '%s'", what, g_last.c_str(), must_contain.c_str());
}

void test_normal_run() {
    fmi3Instance c = ready();
    HCHECK(c != nullptr, "instantiate");
    const double tau = 1000.0;
    HCHECK(api.SetFloat64(c, &kTauX, 1, &tau, 1) == fmi3OK, "set tau.X");
    double t = 0.0;
    StepOut o;
    for (int k = 0; k < 100; ++k) {
        HCHECK(step(c, t, 0.01, &o) == fmi3OK, "step %d", k);
        t = (k + 1) * 0.01;
    }
    HCHECK(!o.event && !o.terminate && !o.early, "out-parameters all false");
    HCHECK(std::fabs(o.last - 1.0) < 1e-12, "lastSuccessfulTime %g", o.last);
    HCHECK(get1(c, kNuU) > 0.1 && get1(c, kEtaX) > 0.0 && get1(c, kNuDotU) > 0.0, "surge accelerates");
    HCHECK(std::fabs(get1(c, kTime) - 1.0) < 1e-12, "time variable %g", get1(c, kTime));
    HCHECK(api.Terminate(c) == fmi3OK, "terminate");
    api.FreeInstance(c);
    HCHECK(std::string(api.GetVersion()) == "3.0", "version");
}

void test_state_machine() {
    fmi3Instance c = make();
    expect_error(step(c, 0.0, 0.01), "DoStep in Instantiated", "illegal call in state Instantiated");
    expect_error(api.ExitInitializationMode(c), "Exit before Enter", "illegal call in state Instantiated");
    HCHECK(api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0) == fmi3OK, "enter");
    expect_error(api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), "Enter twice", "InitializationMode");
    HCHECK(api.ExitInitializationMode(c) == fmi3OK, "exit");
    expect_error(api.EnterStepMode(c), "EnterStepMode", "not supported");
    HCHECK(api.Terminate(c) == fmi3OK, "terminate");
    expect_error(step(c, 0.0, 0.01), "DoStep in Terminated", "illegal call in state Terminated");
    HCHECK(api.Reset(c) == fmi3OK, "reset");
    HCHECK(api.EnterInitializationMode(c, false, 0.0, 5.0, false, 0.0) == fmi3OK, "enter after reset");
    HCHECK(api.ExitInitializationMode(c) == fmi3OK, "exit after reset");
    HCHECK(step(c, 5.0, 0.01) == fmi3OK, "step after reset");
    api.FreeInstance(c);
}

void test_set_checks() {
    fmi3Instance c = ready();
    const std::vector<double> before = all_reals(c);
    const double one = 1.0, nan = NAN;
    expect_error(api.SetFloat64(c, &kEtaX, 1, &one, 1), "set output", "cannot set output eta.x");
    expect_error(api.SetFloat64(c, &kM, 1, &one, 1), "set fixed parameter", "fixed parameter m cannot be set");
    expect_error(api.SetFloat64(c, &kTauX, 1, &nan, 1), "set NaN", "is not finite");
    expect_error(api.SetFloat64(c, &kTime, 1, &one, 1), "set time", "independent variable time");
    const fmi3ValueReference bad = 999;
    expect_error(api.SetFloat64(c, &bad, 1, &one, 1), "unknown vr", "unknown value reference 999");
    expect_error(api.SetFloat64(c, &kTauX, 1, &one, 2), "nValues", "nValues = 2 differs");
    double out[2];
    expect_error(api.GetFloat64(c, &kTauX, 1, out, 2), "get nValues", "nValues = 2 differs");
    expect_error(api.GetFloat64(c, &kMunk, 1, out, 1), "get Boolean as Float64", "no Float64 variable has it");
    const fmi3Int32 i32 = 1;
    expect_error(api.SetInt32(c, &kTauX, 1, &i32, 1), "SetInt32", "no Int32 variable has it");
    // a mixed list: nothing is set when one entry is bad
    const fmi3ValueReference two[2] = {kTauX, kEtaX};
    const double vals[2] = {5.0, 5.0};
    expect_error(api.SetFloat64(c, two, 2, vals, 2), "mixed set", "nothing was set");
    HCHECK(all_reals(c) == before, "refused sets left the instance unchanged");
    fmi3Boolean munk = false;
    HCHECK(api.GetBoolean(c, &kMunk, 1, &munk, 1) == fmi3OK, "get munk");
    api.FreeInstance(c);
}

void test_step_checks_and_limits() {
    fmi3Instance c = ready(0.0, true, 10.0);
    const std::vector<double> before = all_reals(c);
    StepOut o;
    expect_error(step(c, 0.0, 0.0, &o), "h = 0", "must be finite and > 0");
    HCHECK(o.last == 0.0, "lastSuccessfulTime on refusal %g", o.last);
    expect_error(step(c, 0.0, -1.0), "h < 0", "must be finite and > 0");
    expect_error(step(c, 0.0, NAN), "h NaN", "must be finite and > 0");
    expect_error(step(c, 0.0, 1e9), "h = 1e9", "exceeds the largest step of 3600 s");
    expect_error(step(c, 0.0, 1e308), "h = 1e308", "exceeds the largest step");
    expect_error(step(c, 0.5, 0.01), "t_c mismatch", "does not match the FMU time");
    expect_error(step(c, 0.0, 11.0), "beyond stop", "beyond stopTime");
    expect_error(api.DoStep(c, 0.0, 0.01, true, nullptr, nullptr, nullptr, nullptr), "NULL outs", "is NULL");
    HCHECK(all_reals(c) == before, "refused steps left the instance unchanged");
    api.FreeInstance(c);
    c = ready(100.0);
    expect_error(step(c, 100.0, 1e-15), "tiny h", "too small to advance the time");
    api.FreeInstance(c);
    // more sub-steps than the limit: h = 3600 s with h_max = 1e-3 s needs 3.6e6
    c = make();
    api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0);
    const double hm = 1e-3;
    api.SetFloat64(c, &kHMax, 1, &hm, 1);
    HCHECK(api.ExitInitializationMode(c) == fmi3OK, "exit with h_max 1e-3");
    expect_error(step(c, 0.0, 3600.0), "too many sub-steps", "more than the limit of 1000000 per call");
    api.FreeInstance(c);
    for (double tiny : {5e-324, 1e-300, 1e-7, 2.0}) {
        c = make();
        api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0);
        api.SetFloat64(c, &kHMax, 1, &tiny, 1);
        expect_error(api.ExitInitializationMode(c), "h_max outside the limits", "outside the sub-step limits");
        api.FreeInstance(c);
    }
}

void test_instantiate_checks() {
    HCHECK(make("h", "{00000000-0000-8000-8000-000000000000}") == nullptr, "wrong token");
    HCHECK(contains(g_last, "instantiationToken"), "log names the token: %s", g_last.c_str());
    HCHECK(make("") == nullptr, "empty name");
    HCHECK(api.InstantiateCoSimulation("h", token.c_str(), nullptr, false, false, true, false, nullptr, 0, nullptr,
                                       logger, nullptr) == nullptr,
           "event mode refused");
    HCHECK(contains(g_last, "hasEventMode"), "log: %s", g_last.c_str());
    HCHECK(api.InstantiateModelExchange("h", token.c_str(), nullptr, false, false, nullptr, logger) == nullptr, "ME");
    fmi3Instance quiet = api.InstantiateCoSimulation("q", token.c_str(), nullptr, false, false, false, false, nullptr,
                                                     0, nullptr, nullptr, nullptr);
    HCHECK(quiet != nullptr, "a NULL logger is allowed");
    HCHECK(step(quiet, 0.0, 0.01) == fmi3Error, "errors without a logger");
    api.FreeInstance(quiet);
}

void test_unsupported() {
    fmi3Instance c = ready();
    expect_error(api.EnterEventMode(c), "EnterEventMode", "not supported");
    expect_error(api.EnterConfigurationMode(c), "EnterConfigurationMode", "not supported");
    expect_error(api.GetDirectionalDerivative(c, nullptr, 0, nullptr, 0, nullptr, 0, nullptr, 0), "dd", "not supported");
    expect_error(api.SetTime(c, 1.0), "SetTime", "Co-Simulation only");
    expect_error(api.GetOutputDerivatives(c, nullptr, 0, nullptr, nullptr, 0), "outder", "maxOutputDerivativeOrder");
    expect_error(api.ActivateModelPartition(c, 0, 0.0), "partition", "not supported");
    HCHECK(api.SetDebugLogging(c, true, 0, nullptr) == fmi3OK, "debug logging on");
    const fmi3String cats[] = {"nope"};
    expect_error(api.SetDebugLogging(c, true, 1, cats), "bad category", "unknown log category 'nope'");
    api.FreeInstance(c);
    HCHECK(api.DoStep(nullptr, 0, 0.01, true, nullptr, nullptr, nullptr, nullptr) == fmi3Error, "NULL instance");
}

std::vector<fmi3Byte> serialize(fmi3Instance c, fmi3FMUState s) {
    size_t n = 0;
    api.SerializedFMUStateSize(c, s, &n);
    std::vector<fmi3Byte> b(n);
    api.SerializeFMUState(c, s, b.data(), n);
    return b;
}

void test_states() {
    fmi3Instance c = ready();
    const double tau = 500.0;
    api.SetFloat64(c, &kTauX, 1, &tau, 1);
    double t = 0.0;
    for (int k = 0; k < 10; ++k, t = k * 0.01) step(c, t, 0.01);
    fmi3FMUState s = nullptr;
    HCHECK(api.GetFMUState(c, &s) == fmi3OK && s, "get state");
    const std::vector<double> saved = all_reals(c);
    for (int k = 10; k < 20; ++k, t = k * 0.01) step(c, t, 0.01);
    const std::vector<double> later = all_reals(c);
    HCHECK(api.SetFMUState(c, s) == fmi3OK, "set state");
    HCHECK(all_reals(c) == saved, "state restored");
    for (int k = 10; k < 20; ++k) step(c, k * 0.01, 0.01);
    HCHECK(all_reals(c) == later, "replay from the state is bit-identical");
    const std::vector<fmi3Byte> blob = serialize(c, s);
    HCHECK(blob.size() > 100 && std::memcmp(blob.data(), "FMI3CSST", 8) == 0, "blob carries FMI 3");
    fmi3FMUState d = nullptr;
    HCHECK(api.DeserializeFMUState(c, blob.data(), blob.size(), &d) == fmi3OK && d, "deserialize");
    // corruption of every byte: refused with a message, or (in padding) accepted unchanged
    const std::vector<double> now = all_reals(c);
    int refused = 0;
    for (std::size_t i = 0; i < blob.size(); ++i) {
        std::vector<fmi3Byte> bad = blob;
        bad[i] ^= 0x5a;
        fmi3FMUState x = nullptr;
        const fmi3Status r = api.DeserializeFMUState(c, bad.data(), bad.size(), &x);
        if (r == fmi3OK) {
            HCHECK(x != nullptr, "accepted blob gives a state");
            api.FreeFMUState(c, &x);
        } else {
            ++refused;
            HCHECK(r == fmi3Error && contains(g_last, "check failed"), "byte %zu: %s", i, g_last.c_str());
        }
    }
    HCHECK(refused > static_cast<int>(blob.size()) / 2, "most corruptions refused (%d of %zu)", refused, blob.size());
    HCHECK(all_reals(c) == now, "refused blobs left the instance unchanged");
    // an FMI 2.0 blob is refused by name
    std::vector<fmi3Byte> other = blob;
    other[3] = '2';
    fmi3FMUState x = nullptr;
    expect_error(api.DeserializeFMUState(c, other.data(), other.size(), &x), "FMI 2 blob", "FMI 2.0");
    expect_error(api.DeserializeFMUState(c, blob.data(), 10, &x), "short blob", "size check failed");
    HCHECK(api.FreeFMUState(c, &s) == fmi3OK && s == nullptr, "free state");
    HCHECK(api.FreeFMUState(c, &d) == fmi3OK, "free deserialized");
    api.FreeInstance(c);  // frees any state still held
}

void test_variable_step_size() {
    fmi3Instance a = ready(), b = ready();
    const double tau = 800.0;
    api.SetFloat64(a, &kTauX, 1, &tau, 1);
    api.SetFloat64(b, &kTauX, 1, &tau, 1);
    HCHECK(step(a, 0.0, 0.07) == fmi3OK, "one 0.07 step");
    double t = 0.0;
    for (double h : {0.01, 0.02, 0.04}) {
        HCHECK(step(b, t, h) == fmi3OK, "step %g", h);
        t += h;
    }
    HCHECK(std::fabs(get1(a, kNuU) - get1(b, kNuU)) < 1e-9, "variable steps agree");
    api.FreeInstance(a);
    api.FreeInstance(b);
}

void test_cycles() {
    for (int i = 0; i < 1000; ++i) {
        fmi3Instance c = ready();
        if (!c) {
            HCHECK(false, "cycle %d", i);
            return;
        }
        step(c, 0.0, 0.01);
        fmi3FMUState s = nullptr;
        api.GetFMUState(c, &s);  // left for FreeInstance to release
        api.FreeInstance(c);
    }
    HCHECK(true, "1000 cycles");
}

// Calls on a handle that is not live (freed, freed twice, never ours): fmi3Error (or nothing, for
// FreeInstance), no log line (a freed instance's logger is gone), no memory touched (ASan).
void expect_dead(fmi3Instance c, const char* what) {
    const int logged = g_logged;
    double v = 0.0;
    fmi3Boolean b = false;
    fmi3Int32 i32 = 0;
    fmi3FMUState s = nullptr;
    std::size_t size = 0;
    fmi3Byte byte = 0;
    const char* category = "logCalls";
    StepOut o;
    const fmi3Status st[] = {
        api.SetDebugLogging(c, true, 1, &category),
        api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
        api.ExitInitializationMode(c),
        api.Terminate(c),
        api.Reset(c),
        api.GetFloat64(c, &kTauX, 1, &v, 1),
        api.SetFloat64(c, &kTauX, 1, &v, 1),
        api.GetBoolean(c, &kMunk, 1, &b, 1),
        api.SetBoolean(c, &kMunk, 1, &b, 1),
        api.GetInt32(c, &kTauX, 1, &i32, 1),
        step(c, 0.0, 0.01, &o),
        api.GetFMUState(c, &s),
        api.SetFMUState(c, s),
        api.FreeFMUState(c, &s),
        api.SerializedFMUStateSize(c, s, &size),
        api.SerializeFMUState(c, s, &byte, 1),
        api.DeserializeFMUState(c, &byte, 1, &s),
        api.EnterEventMode(c),
        api.EnterStepMode(c),
    };
    int not_error = 0;
    for (fmi3Status x : st) not_error += x != fmi3Error;
    HCHECK(not_error == 0, "%s: %d calls did not return fmi3Error", what, not_error);
    api.FreeInstance(c);  // a second free: ignored
    HCHECK(g_logged == logged, "%s: %d log lines through a dead handle", what, g_logged - logged);
}

void test_freed_handles() {
    fmi3Instance a = ready();
    HCHECK(step(a, 0.0, 0.01) == fmi3OK, "step");
    fmi3FMUState sa = nullptr;
    api.GetFMUState(a, &sa);
    api.FreeInstance(a);
    expect_dead(a, "after FreeInstance");
    // another instance created in between: the stale handle neither reaches nor frees it
    fmi3Instance b = ready();
    HCHECK(b != a, "a freed handle was handed out again");
    expect_dead(a, "stale handle with a new instance live");
    StepOut o;
    HCHECK(step(b, 0.0, 0.01, &o) == fmi3OK && o.last == 0.01, "the new instance was disturbed");
    api.FreeInstance(b);
    expect_dead(b, "second instance freed");
    harness::for_foreign_handles(expect_dead);
}

// Instances live, step and die in several threads at once; each thread also calls through its own
// freed handles. No logger (FMI 3.0 allows NULL), statuses only.
void test_threads() {
    const int bad = harness::run_threads<fmi3Instance>(
        4, 100,
        [](int seed, fmi3Instance& c) {
            c = api.InstantiateCoSimulation("t", token.c_str(), nullptr, false, false, false, false, nullptr, 0,
                                            nullptr, nullptr, nullptr);
            if (!c || api.EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0) != fmi3OK ||
                api.ExitInitializationMode(c) != fmi3OK)
                return 1;
            const double tau = 100.0 * seed;
            int n = api.SetFloat64(c, &kTauX, 1, &tau, 1) != fmi3OK;
            for (int i = 0; i < 10; ++i) n += step(c, 0.01 * i, 0.01) != fmi3OK;
            api.FreeInstance(c);
            return n;
        },
        [](fmi3Instance stale) {
            const bool refused = step(stale, 0.1, 0.01) == fmi3Error;
            api.FreeInstance(stale);
            return refused;
        });
    HCHECK(bad == 0, "%d unexpected statuses in 4 threads", bad);
}

// The agreement run: default vehicle, inputs and step sizes from `in`, outputs to `out`.
int run_schedule(const char* in_path, const char* out_path) {
    fmi3Instance c = ready();
    if (!c) {
        std::fprintf(stderr, "instantiate failed: %s\n", g_last.c_str());
        return 1;
    }
    fmi3ValueReference vr[8];
    for (int i = 0; i < 8; ++i) vr[i] = V(harness::kInputNames[i]);
    const int rc = harness::run_schedule(
        in_path, out_path,
        [&](double t, double h, const double* inputs) {
            return api.SetFloat64(c, vr, 8, inputs, 8) == fmi3OK && step(c, t, h) == fmi3OK;
        },
        [&]() {
            std::vector<fmi3ValueReference> out_vr;
            for (const char* name : harness::kOutputNames) out_vr.push_back(V(name));
            std::vector<double> y(out_vr.size());
            api.GetFloat64(c, out_vr.data(), out_vr.size(), y.data(), y.size());
            return y;
        },
        &g_last);
    api.FreeInstance(c);
    return rc;
}

}  // namespace

int main(int argc, char** argv) {
    const bool schedule = argc == 6 && std::string(argv[3]) == "--schedule";
    if (argc != 3 && !schedule) {
        std::fprintf(stderr, "usage: %s LIBRARY modelDescription.xml [--schedule IN OUT]\n", argv[0]);
        return 2;
    }
    token = harness::read_attribute(argv[2], "instantiationToken");
    load_value_references(argv[2]);
    api.lib = harness::open_library(argv[1]);
    if (!api.lib || token.empty()) {
        std::fprintf(stderr, "cannot load %s (%s) or read the token of %s\n", argv[1],
                     harness::load_error().c_str(), argv[2]);
        return 2;
    }
#define LOAD(n)                                                                    \
    api.n = reinterpret_cast<fmi3##n##TYPE*>(harness::find_symbol(api.lib, "fmi3" #n));    \
    if (!api.n) {                                                                  \
        std::fprintf(stderr, "missing export fmi3" #n "\n");                       \
        return 1;                                                                  \
    }
    FMI3_FUNCS(LOAD)
#undef LOAD
    if (schedule) {
        const int rc = run_schedule(argv[4], argv[5]);
        harness::close_library(api.lib);
        return rc;
    }
    const harness::Test tests[] = {{"normal_run", test_normal_run},
                                   {"state_machine", test_state_machine},
                                   {"set_checks", test_set_checks},
                                   {"step_checks_and_limits", test_step_checks_and_limits},
                                   {"instantiate_checks", test_instantiate_checks},
                                   {"unsupported", test_unsupported},
                                   {"states", test_states},
                                   {"variable_step_size", test_variable_step_size},
                                   {"instantiate_free_1000", test_cycles},
                                   {"freed_and_foreign_handles", test_freed_handles},
                                   {"threads", test_threads}};
    const int rc = harness::run_all(tests);
    harness::close_library(api.lib);
    return rc;
}

// Native harness: loads the built FMU library (dlopen, or LoadLibrary when cross-compiled for
// Windows and run under wine) and drives the whole FMI 2.0 CS API, including every bad call of
// plant.md section 4. Built and run under ASan/UBSan with -DAUV_SANITIZE=ON.
// Usage: fmi2_harness LIBRARY modelDescription.xml                     the checks below
//        fmi2_harness LIBRARY modelDescription.xml --schedule IN OUT   a run for agreement tests:
//          IN has one line per step "h tau.X .. tau.N current.speed current.direction", OUT gets
//          one line per communication point (t0 first) with the 18 outputs; every number as the
//          16 hex digits of its IEEE-754 bits, so nothing is lost to decimal conversion.
#include <fmi2FunctionTypes.h>

#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "harness_common.hpp"
#include "harness_loader.hpp"

namespace {

using harness::close_library;
using harness::find_symbol;
using harness::Library;
using harness::load_error;
using harness::open_library;

int g_failures = 0, g_checks = 0;
#define CHECK(cond, ...)                                                \
    do {                                                                \
        ++g_checks;                                                     \
        if (!(cond)) {                                                  \
            ++g_failures;                                               \
            std::printf("FAIL line %d: %s: ", __LINE__, #cond);         \
            std::printf(__VA_ARGS__);                                   \
            std::printf("\n");                                          \
        }                                                               \
    } while (0)

std::string g_last;  // last logged message, after printf formatting (as an importer would do)
int g_logged = 0;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    std::vsnprintf(buf, sizeof buf, message, ap);  // the FMU passes no arguments: every '%' is doubled
    va_end(ap);
    g_last = buf;
    ++g_logged;
}

struct Api {
    Library lib = nullptr;
#define FMI2_FUNCS(X)                                                                                    \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment) \
    X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger)    \
    X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate)          \
    X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate)   \
    X(GetDirectionalDerivative) X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep)           \
    X(CancelStep) X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)
#define DECL(n) fmi2##n##TYPE* n = nullptr;
    FMI2_FUNCS(DECL)
#undef DECL
};

Api api;
std::string guid;
fmi2CallbackFunctions callbacks = {logger, nullptr, nullptr, nullptr, nullptr};

// value references, read from modelDescription.xml in main(); a block's entries follow its first
harness::ValueReferences V;
fmi2ValueReference TAU, CUR_SPEED, ETA, NU, NU_DOT, ETA0, NU0, M, W, I_O, M_A, D_0, H_MAX, MUNK;

void load_value_references(const char* xml) {
    V.load(xml);
    TAU = V("tau.X"), CUR_SPEED = V("current.speed"), ETA = V("eta.x");
    NU = V("nu.u"), NU_DOT = V("nu_dot.u"), ETA0 = V("eta0.x"), NU0 = V("nu0.u"), M = V("m"), W = V("W");
    I_O = V("I_o[1,1]"), M_A = V("M_A[1,1]"), D_0 = V("D_0[1]"), H_MAX = V("h_max"), MUNK = V("munk");
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

fmi2Component make(const char* name = "h", const char* g = nullptr) {
    return api.Instantiate(name, fmi2CoSimulation, g ? g : guid.c_str(), "", &callbacks, fmi2False, fmi2False);
}

fmi2Component ready(double start = 0.0, bool stop = false, double stop_time = 0.0) {
    fmi2Component c = make();
    api.SetupExperiment(c, fmi2False, 0.0, start, stop ? fmi2True : fmi2False, stop_time);
    api.EnterInitializationMode(c);
    api.ExitInitializationMode(c);
    return c;
}

std::vector<double> outputs(fmi2Component c) {
    std::vector<fmi2ValueReference> vr;
    for (const char* name : harness::kOutputNames) vr.push_back(V(name));
    std::vector<double> y(vr.size());
    CHECK(api.GetReal(c, vr.data(), vr.size(), y.data()) == fmi2OK, "GetReal outputs");
    return y;
}

double get1(fmi2Component c, fmi2ValueReference vr) {
    double v = NAN;
    api.GetReal(c, &vr, 1, &v);
    return v;
}

void set_inputs(fmi2Component c, int k) {
    fmi2ValueReference vr[8];
    for (int i = 0; i < 8; ++i) vr[i] = V(harness::kInputNames[i]);
    const double v[8] = {300.0 + 50.0 * std::sin(0.1 * k), 100.0 * std::cos(0.07 * k), -50.0, 20.0, 300.0,
                         1500.0 * std::sin(0.05 * k), 0.3, 0.9 + 0.001 * k};
    api.SetReal(c, vr, 8, v);
}

void run(fmi2Component c, double& t, int steps, double h = 0.01, int k0 = 0) {
    for (int k = 0; k < steps; ++k) {
        set_inputs(c, k0 + k);
        CHECK(api.DoStep(c, t, h, fmi2True) == fmi2OK, "DoStep at t=%g: %s", t, g_last.c_str());
        t += h;
    }
}

void test_normal_run() {
    fmi2Component c = ready();
    CHECK(c != nullptr, "instantiate");
    double t = 0.0;
    run(c, t, 2000);
    const std::vector<double> y = outputs(c);
    bool finite = true;
    for (double v : y) finite = finite && std::isfinite(v);
    CHECK(finite, "outputs finite");
    double last = -1;
    CHECK(api.GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK && std::fabs(last - 20.0) < 1e-9,
          "last successful time %g", last);
    fmi2Boolean term = fmi2True;
    CHECK(api.GetBooleanStatus(c, fmi2Terminated, &term) == fmi2OK && term == fmi2False, "terminated status");
    CHECK(std::fabs(y[5]) > 1e-3, "yaw moved");
    CHECK(api.Terminate(c) == fmi2OK, "terminate");
    CHECK(api.DoStep(c, t, 0.01, fmi2True) == fmi2Error && contains(g_last, "illegal call in state Terminated"),
          "step after terminate: %s", g_last.c_str());
    api.FreeInstance(c);
}

void expect_error(fmi2Status s, const char* what, const std::string& must_contain) {
    CHECK(s == fmi2Error, "%s returned %d", what, s);
    CHECK(contains(g_last, must_contain), "%s: log '%s' lacks '%s'", what, g_last.c_str(), must_contain.c_str());
}

void test_state_machine() {
    fmi2Component c = make();
    double v = 0;
    fmi2ValueReference vr = ETA;
    expect_error(api.DoStep(c, 0.0, 0.01, fmi2True), "DoStep in Instantiated", "fmi2DoStep: illegal call in state Instantiated");
    expect_error(api.ExitInitializationMode(c), "Exit before Enter", "illegal call in state Instantiated");
    expect_error(api.GetReal(c, &vr, 1, &v), "GetReal in Instantiated", "illegal call in state Instantiated");
    expect_error(api.Terminate(c), "Terminate in Instantiated", "illegal call");
    CHECK(api.EnterInitializationMode(c) == fmi2OK, "enter");
    expect_error(api.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0), "Setup in Init", "illegal call in state InitializationMode");
    expect_error(api.EnterInitializationMode(c), "Enter twice", "illegal call");
    CHECK(api.GetReal(c, &vr, 1, &v) == fmi2OK && v == 0.0, "outputs in Init mode");
    CHECK(api.ExitInitializationMode(c) == fmi2OK, "exit");
    expect_error(api.ExitInitializationMode(c), "Exit twice", "illegal call in state StepComplete");
    expect_error(api.EnterInitializationMode(c), "Enter after init", "illegal call in state StepComplete");
    CHECK(api.Reset(c) == fmi2OK, "reset");
    expect_error(api.DoStep(c, 0.0, 0.01, fmi2True), "DoStep after Reset", "illegal call in state Instantiated");
    api.FreeInstance(c);
    // null component: an error, no crash
    CHECK(api.DoStep(nullptr, 0, 0.01, fmi2True) == fmi2Error, "null component");
    CHECK(api.SetReal(nullptr, &vr, 1, &v) == fmi2Error, "null component");
    api.FreeInstance(nullptr);
}

void test_set_real_checks() {
    fmi2Component c = ready();
    double t = 0.0;
    run(c, t, 10);
    const std::vector<double> before = outputs(c);
    const double tau_before = get1(c, TAU);
    fmi2ValueReference vr2[2] = {TAU, 9999};
    double v2[2] = {123.0, 1.0};
    expect_error(api.SetReal(c, vr2, 2, v2), "unknown vr", "9999");
    CHECK(get1(c, TAU) == tau_before, "partial SetReal applied");
    fmi2ValueReference vr = TAU + 1;
    double nan = std::nan("");
    expect_error(api.SetReal(c, &vr, 1, &nan), "NaN input", "tau.Y");
    double inf = INFINITY;
    vr = CUR_SPEED;
    expect_error(api.SetReal(c, &vr, 1, &inf), "Inf input", "current.speed");
    vr = ETA;
    double one = 1.0;
    expect_error(api.SetReal(c, &vr, 1, &one), "set output", "eta.x");
    vr = M;
    expect_error(api.SetReal(c, &vr, 1, &one), "fixed parameter after init", "fixed parameter m");
    fmi2Boolean b = fmi2True;
    fmi2ValueReference bvr = MUNK;
    expect_error(api.SetBoolean(c, &bvr, 1, &b), "munk after init", "munk");
    bvr = 5;
    expect_error(api.GetBoolean(c, &bvr, 1, &b), "unknown Boolean vr", "5");
    fmi2Integer i = 0;
    expect_error(api.GetInteger(c, &bvr, 1, &i), "Integer vr", "unknown value reference");
    fmi2String s = nullptr;
    expect_error(api.GetString(c, &bvr, 1, &s), "String vr", "unknown value reference");
    CHECK(api.GetReal(c, nullptr, 0, nullptr) == fmi2OK, "nvr = 0 is fine");
    const std::vector<double> after = outputs(c);
    CHECK(before == after, "outputs changed by refused calls");
    const char* bad_cat = "noSuchCategory";
    expect_error(api.SetDebugLogging(c, fmi2True, 1, &bad_cat), "bad category", "noSuchCategory");
    // a message carrying '%' arrives intact through the importer's printf (every '%' doubled)
    const char* pct_cat = "50%s%d%%";
    expect_error(api.SetDebugLogging(c, fmi2True, 1, &pct_cat), "percent category", "'50%s%d%%'");
    const char* good_cat = "logCalls";
    CHECK(api.SetDebugLogging(c, fmi2True, 1, &good_cat) == fmi2OK, "debug logging on");
    const int n0 = g_logged;
    run(c, t, 1);
    CHECK(g_logged > n0, "logCalls logs calls");
    CHECK(api.SetDebugLogging(c, fmi2False, 0, nullptr) == fmi2OK, "debug logging off");
    api.FreeInstance(c);
}

void test_do_step_checks() {
    fmi2Component c = ready(0.0, true, 1.0);
    double t = 0.0;
    run(c, t, 10);
    const std::vector<double> before = outputs(c);
    expect_error(api.DoStep(c, t, 0.0, fmi2True), "h = 0", "must be finite and > 0");
    expect_error(api.DoStep(c, t, -0.01, fmi2True), "h < 0", "> 0");
    expect_error(api.DoStep(c, t + 0.5, 0.01, fmi2True), "wrong communication point", "does not match the FMU time");
    CHECK(contains(g_last, "= 0.6 s") && contains(g_last, "FMU time 0.09999999999999999 s"), "both times in '%s'", g_last.c_str());
    expect_error(api.DoStep(c, t, 5.0, fmi2True), "beyond stopTime", "beyond stopTime");
    CHECK(outputs(c) == before, "state changed by refused steps");
    double last = 0;
    api.GetRealStatus(c, fmi2LastSuccessfulTime, &last);
    CHECK(std::fabs(last - 0.1) < 1e-12, "time changed by refused steps: %g", last);
    // drift within the tolerance is accepted
    CHECK(api.DoStep(c, t + 1e-12, 0.01, fmi2True) == fmi2OK, "tolerated drift: %s", g_last.c_str());
    t += 0.01;
    // a step ending exactly at stopTime is fine, with float sums
    while (t < 1.0 - 0.005) {
        CHECK(api.DoStep(c, t, 0.01, fmi2True) == fmi2OK, "step to stop: %s", g_last.c_str());
        t += 0.01;
    }
    expect_error(api.DoStep(c, t, 0.01, fmi2True), "past stopTime", "beyond stopTime");
    api.FreeInstance(c);
}

void test_divergence_rollback() {
    fmi2Component c = ready();
    double t = 0.0;
    run(c, t, 100);
    const std::vector<double> before = outputs(c);
    fmi2ValueReference vr = TAU;
    double huge = 1e12;
    CHECK(api.SetReal(c, &vr, 1, &huge) == fmi2OK, "huge tau accepted as input");
    expect_error(api.DoStep(c, t, 0.05, fmi2True), "diverging step", "step rolled back");
    // the time of the failing sub-step (the first of 5) as the FMU computes it, read back exactly
    // from the message (numbers are logged in their shortest round-trip form)
    const double t_sub = t + 1.0 * 0.05 / 5.0;
    const std::size_t at = g_last.find("at t = ");
    CHECK(contains(g_last, "nu.u = ") && at != std::string::npos &&
              std::strtod(g_last.c_str() + at + 7, nullptr) == t_sub,
          "names component and sub-step time %.17g: %s", t_sub, g_last.c_str());
    CHECK(outputs(c) == before, "rolled back state differs");
    double last = 0;
    api.GetRealStatus(c, fmi2LastSuccessfulTime, &last);
    CHECK(last == t, "time after rollback %g", last);
    double ok = 0.0;
    api.SetReal(c, &vr, 1, &ok);
    CHECK(api.DoStep(c, t, 0.05, fmi2True) == fmi2OK, "retry after rollback: %s", g_last.c_str());
    api.FreeInstance(c);
}

void expect_exit_error(fmi2ValueReference vr, double value, const std::string& must, fmi2ValueReference vr2 = 0,
                       double value2 = 0.0, bool two = false) {
    fmi2Component c = make();
    api.EnterInitializationMode(c);
    CHECK(api.SetReal(c, &vr, 1, &value) == fmi2OK, "set parameter %u", vr);
    if (two) api.SetReal(c, &vr2, 1, &value2);
    expect_error(api.ExitInitializationMode(c), "invalid parameter", must);
    // still in Initialization Mode: fixing the value lets initialization finish
    api.FreeInstance(c);
}

void test_parameter_validation() {
    expect_exit_error(M, -1.0, "m = -1");
    expect_exit_error(W, -5.0, "W = -5");
    expect_exit_error(I_O + 1, 99.0, "I_o[1,2] = 99 and I_o[2,1] = 13.58");
    expect_exit_error(M_A + 5, 1.0, "M_A[1,6]");
    expect_exit_error(M_A, -1e5, "positive definite");
    expect_exit_error(D_0 + 2, -1.0, "D_0[3]");
    expect_exit_error(H_MAX, 0.0, "h_max");
    expect_exit_error(ETA0 + 4, 1.6, "eta0.theta");
    // setting both mirror entries is accepted
    fmi2Component c = make();
    api.EnterInitializationMode(c);
    const fmi2ValueReference pair[2] = {I_O + 1, I_O + 3};
    const double vals[2] = {20.0, 20.0};
    CHECK(api.SetReal(c, pair, 2, vals) == fmi2OK, "set pair");
    // Init-mode outputs: eta0, nu0 and nu_dot(x0) with the current inputs
    const fmi2ValueReference e0[2] = {ETA0 + 5, NU0};
    const double e0v[2] = {2.5, 1.0};
    api.SetReal(c, e0, 2, e0v);
    CHECK(get1(c, ETA + 5) == 2.5 && get1(c, NU) == 1.0, "Init-mode outputs are eta0/nu0");
    CHECK(get1(c, NU_DOT) < 0.0, "nu_dot(x0) decelerates: %g", get1(c, NU_DOT));
    CHECK(api.ExitInitializationMode(c) == fmi2OK, "valid pair: %s", g_last.c_str());
    CHECK(get1(c, ETA + 5) == 2.5, "eta.psi = eta0.psi exactly at t0");
    api.FreeInstance(c);
}

void test_instantiate_checks() {
    g_last.clear();
    CHECK(make("x", "{00000000-0000-0000-0000-000000000000}") == nullptr, "wrong GUID accepted");
    CHECK(contains(g_last, "GUID"), "GUID message: %s", g_last.c_str());
    CHECK(api.Instantiate("x", fmi2ModelExchange, guid.c_str(), "", &callbacks, fmi2False, fmi2False) == nullptr,
          "ModelExchange accepted");
    CHECK(contains(g_last, "Co-Simulation"), "type message: %s", g_last.c_str());
    CHECK(api.Instantiate("", fmi2CoSimulation, guid.c_str(), "", &callbacks, fmi2False, fmi2False) == nullptr,
          "empty name accepted");
    CHECK(api.Instantiate("x", fmi2CoSimulation, guid.c_str(), "", nullptr, fmi2False, fmi2False) == nullptr,
          "null callbacks accepted");
    CHECK(std::string(api.GetVersion()) == "2.0", "version");
    CHECK(std::string(api.GetTypesPlatform()) == "default", "types platform");
}

void test_unsupported() {
    fmi2Component c = ready();
    fmi2ValueReference vr = ETA;
    double v = 0;
    fmi2Integer order = 1;
    expect_error(api.GetDirectionalDerivative(c, &vr, 1, &vr, 1, &v, &v), "dir der", "not supported");
    expect_error(api.SetRealInputDerivatives(c, &vr, 1, &order, &v), "input der", "not supported");
    expect_error(api.GetRealOutputDerivatives(c, &vr, 1, &order, &v), "output der", "not supported");
    expect_error(api.CancelStep(c), "cancel", "not supported");
    fmi2Status st;
    expect_error(api.GetStatus(c, fmi2DoStepStatus, &st), "status", "not supported");
    fmi2Integer iv;
    expect_error(api.GetIntegerStatus(c, fmi2DoStepStatus, &iv), "int status", "not supported");
    fmi2String sv;
    expect_error(api.GetStringStatus(c, fmi2PendingStatus, &sv), "string status", "not supported");
    expect_error(api.GetRealStatus(c, fmi2DoStepStatus, &v), "real status kind", "not supported");
    api.FreeInstance(c);
}

std::vector<fmi2Byte> serialize(fmi2Component c, fmi2FMUstate s) {
    size_t n = 0;
    CHECK(api.SerializedFMUstateSize(c, s, &n) == fmi2OK, "size");
    std::vector<fmi2Byte> b(n);
    CHECK(api.SerializeFMUstate(c, s, b.data(), n) == fmi2OK, "serialize");
    return b;
}

void test_states() {
    fmi2Component c = ready();
    double t = 0.0;
    run(c, t, 150);
    fmi2FMUstate s = nullptr;
    CHECK(api.GetFMUstate(c, &s) == fmi2OK && s, "get state");
    const double t_saved = t;
    run(c, t, 300, 0.01, 150);
    const std::vector<double> y1 = outputs(c);
    CHECK(api.SetFMUstate(c, s) == fmi2OK, "set state: %s", g_last.c_str());
    t = t_saved;
    run(c, t, 300, 0.01, 150);
    CHECK(outputs(c) == y1, "replay after set state not bit-identical");

    // serialize, deserialize into a fresh instance, replay there
    const std::vector<fmi2Byte> blob = serialize(c, s);
    fmi2Component d = make("other");
    fmi2FMUstate ds = nullptr;
    CHECK(api.DeSerializeFMUstate(d, blob.data(), blob.size(), &ds) == fmi2OK, "deserialize: %s", g_last.c_str());
    CHECK(api.SetFMUstate(d, ds) == fmi2OK, "set deserialized: %s", g_last.c_str());
    t = t_saved;
    run(d, t, 300, 0.01, 150);
    CHECK(outputs(d) == y1, "replay of a deserialized state not bit-identical");

    // corrupt blobs: each names its check and leaves *state untouched
    auto refused = [&](std::vector<fmi2Byte> b, const char* check) {
        fmi2FMUstate x = nullptr;
        expect_error(api.DeSerializeFMUstate(d, b.data(), b.size(), &x), check, check);
        CHECK(x == nullptr, "state allocated for a corrupt blob");
    };
    std::vector<fmi2Byte> b = blob;
    b[b.size() - 20] ^= 0x5a;
    refused(b, "checksum");
    b = blob;
    b[0] = 'X';
    refused(b, "magic");
    b = blob;
    b[8] = 99;
    refused(b, "version");
    b = blob;
    b.resize(b.size() - 7);
    refused(b, "size");
    b = blob;
    b.resize(10);
    refused(b, "size");
    b = blob;
    b[32 + 3] ^= 0x01;  // inside the GUID field (header: magic 8, version 4, size 4, payload 8, guid)
    refused(b, "GUID");
    CHECK(api.SetFMUstate(d, reinterpret_cast<fmi2FMUstate>(&b)) == fmi2Error, "foreign pointer accepted");
    // every single flipped byte anywhere in the blob is refused
    int accepted = 0;
    for (std::size_t i = 0; i < blob.size(); ++i) {
        b = blob;
        b[i] = static_cast<fmi2Byte>(b[i] ^ 0x10);
        fmi2FMUstate x = nullptr;
        if (api.DeSerializeFMUstate(d, b.data(), b.size(), &x) != fmi2Error || x != nullptr) ++accepted;
    }
    CHECK(accepted == 0, "%d of %zu single-byte corruptions accepted", accepted, blob.size());

    // a state taken in Instantiated restores Instantiated
    fmi2Component e = make("e");
    fmi2FMUstate es = nullptr;
    api.GetFMUstate(e, &es);
    api.EnterInitializationMode(e);
    api.ExitInitializationMode(e);
    CHECK(api.SetFMUstate(e, es) == fmi2OK, "set early state");
    expect_error(api.DoStep(e, 0.0, 0.01, fmi2True), "state machine restored", "illegal call in state Instantiated");
    api.FreeFMUstate(e, &es);
    CHECK(es == nullptr, "free sets NULL");
    api.FreeInstance(e);

    // two instances are independent
    fmi2Component a = ready(), a2 = ready();
    double ta = 0, tb = 0;
    run(a, ta, 100);
    const std::vector<double> ya = outputs(a);
    run(a2, tb, 50);
    fmi2ValueReference vr = TAU;
    double big = 5000;
    api.SetReal(a2, &vr, 1, &big);
    api.DoStep(a2, tb, 0.01, fmi2True);
    CHECK(outputs(a) == ya, "instances interfere");
    api.FreeInstance(a);
    api.FreeInstance(a2);

    api.FreeFMUstate(c, &s);
    api.FreeFMUstate(d, &ds);
    api.FreeInstance(c);
    api.FreeInstance(d);
}

void test_reset_repeats() {
    fmi2Component c = ready();
    double t = 0.0;
    run(c, t, 200);
    const std::vector<double> y1 = outputs(c);
    CHECK(api.Reset(c) == fmi2OK, "reset");
    api.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
    api.EnterInitializationMode(c);
    api.ExitInitializationMode(c);
    t = 0.0;
    run(c, t, 200);
    CHECK(outputs(c) == y1, "run after reset differs");
    api.FreeInstance(c);
}

void test_variable_step_size() {
    // one step of 0.07 s (7 sub-steps) agrees with seven steps of 0.01 s; odd sizes are fine
    fmi2Component a = ready(), b = ready();
    const fmi2ValueReference vr[3] = {TAU, TAU + 5, CUR_SPEED};
    const double v[3] = {400.0, 800.0, 0.3};
    api.SetReal(a, vr, 3, v);
    api.SetReal(b, vr, 3, v);
    double ta = 0.0, tb = 0.0;
    for (int k = 0; k < 100; ++k) {
        CHECK(api.DoStep(a, ta, 0.07, fmi2True) == fmi2OK, "h = 0.07: %s", g_last.c_str());
        ta += 0.07;
        for (int i = 0; i < 7; ++i) {
            api.DoStep(b, tb, 0.01, fmi2True);
            tb += 0.01;
        }
    }
    const std::vector<double> ya = outputs(a), yb = outputs(b);
    double worst = 0.0;
    for (std::size_t i = 0; i < 12; ++i) worst = std::fmax(worst, std::fabs(ya[i] - yb[i]));
    CHECK(worst < 1e-9, "0.07 s vs 7 x 0.01 s differ by %g", worst);
    const double hs[6] = {0.001, 0.0333, 0.05, 0.0071, 0.2, 0.013};
    double t = 0.0;
    fmi2Component c = ready();
    for (int k = 0; k < 60; ++k) {
        CHECK(api.DoStep(c, t, hs[k % 6], fmi2True) == fmi2OK, "h = %g: %s", hs[k % 6], g_last.c_str());
        t += hs[k % 6];
    }
    double last = 0.0;
    api.GetRealStatus(c, fmi2LastSuccessfulTime, &last);
    CHECK(std::fabs(last - t) < 1e-12, "time %g after variable steps summing to %g", last, t);
    api.FreeInstance(a);
    api.FreeInstance(b);
    api.FreeInstance(c);
}

void test_cycles() {
    for (int k = 0; k < 1000; ++k) {
        fmi2Component c = ready();
        double t = 0.0;
        run(c, t, 2);
        fmi2FMUstate s = nullptr;
        api.GetFMUstate(c, &s);  // left for FreeInstance to release
        api.FreeInstance(c);
    }
    CHECK(true, "cycles");
}

// Calls on a handle that is not live (freed, freed twice, never ours): Error (or nothing, for
// FreeInstance), no log line (a freed instance's logger is gone), no memory touched (ASan).
void expect_dead(fmi2Component c, const char* what) {
    const int logged = g_logged;
    fmi2ValueReference vr = ETA;
    double v = 0.0;
    fmi2Boolean b = fmi2False;
    fmi2FMUstate s = nullptr;
    std::size_t size = 0;
    fmi2Byte byte = 0;
    const char* category = "logCalls";
    const fmi2Status st[] = {
        api.SetDebugLogging(c, fmi2True, 1, &category),
        api.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
        api.EnterInitializationMode(c),
        api.ExitInitializationMode(c),
        api.Terminate(c),
        api.Reset(c),
        api.GetReal(c, &vr, 1, &v),
        api.SetReal(c, &vr, 1, &v),
        api.GetBoolean(c, &vr, 1, &b),
        api.SetBoolean(c, &vr, 1, &b),
        api.DoStep(c, 0.0, 0.01, fmi2True),
        api.GetFMUstate(c, &s),
        api.SetFMUstate(c, s),
        api.FreeFMUstate(c, &s),
        api.SerializedFMUstateSize(c, s, &size),
        api.SerializeFMUstate(c, s, &byte, 1),
        api.DeSerializeFMUstate(c, &byte, 1, &s),
        api.GetRealStatus(c, fmi2LastSuccessfulTime, &v),
        api.CancelStep(c),
    };
    int not_error = 0;
    for (fmi2Status x : st) not_error += x != fmi2Error;
    CHECK(not_error == 0, "%s: %d calls did not return fmi2Error", what, not_error);
    api.FreeInstance(c);  // a second free: ignored
    CHECK(g_logged == logged, "%s: %d log lines through a dead handle", what, g_logged - logged);
}

void test_freed_handles() {
    // use after free and double free
    fmi2Component a = ready();
    double t = 0.0;
    run(a, t, 5);
    fmi2FMUstate sa = nullptr;
    api.GetFMUstate(a, &sa);
    api.FreeInstance(a);
    expect_dead(a, "after FreeInstance");
    // another instance created in between (the allocator would give it the freed memory):
    // the stale handle neither reaches nor frees it
    fmi2Component b = ready();
    CHECK(b != a, "a freed handle was handed out again");
    expect_dead(a, "stale handle with a new instance live");
    t = 0.0;
    run(b, t, 5);
    CHECK(api.GetRealStatus(b, fmi2LastSuccessfulTime, &t) == fmi2OK && std::fabs(t - 0.05) < 1e-12,
          "the new instance was disturbed: t = %g", t);
    api.FreeInstance(b);
    expect_dead(b, "second instance freed");
    harness::for_foreign_handles(expect_dead);
}

void quiet_logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) {}

// Instances live, step and die in four threads at once; each thread also calls through its own
// freed handles. Statuses only, a silent logger.
void test_threads() {
    static const fmi2CallbackFunctions quiet = {quiet_logger, nullptr, nullptr, nullptr, nullptr};
    const int bad = harness::run_threads<fmi2Component>(
        4, 100,
        [](int seed, fmi2Component& c) {
            c = api.Instantiate("t", fmi2CoSimulation, guid.c_str(), "", &quiet, fmi2False, fmi2False);
            if (!c || api.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
                api.EnterInitializationMode(c) != fmi2OK || api.ExitInitializationMode(c) != fmi2OK)
                return 1;
            const fmi2ValueReference vr = TAU;
            const double tau = 100.0 * seed;
            int n = api.SetReal(c, &vr, 1, &tau) != fmi2OK;
            for (int i = 0; i < 10; ++i) n += api.DoStep(c, 0.01 * i, 0.01, fmi2True) != fmi2OK;
            api.FreeInstance(c);
            return n;
        },
        [](fmi2Component stale) {
            const bool refused = api.DoStep(stale, 0.1, 0.01, fmi2True) == fmi2Error;
            api.FreeInstance(stale);
            return refused;
        });
    CHECK(bad == 0, "%d unexpected statuses in 4 threads", bad);
}

// The agreement run: default vehicle, inputs and step sizes from `in`, outputs to `out`.
int run_schedule(const char* in_path, const char* out_path) {
    fmi2Component c = ready();
    if (!c) {
        std::fprintf(stderr, "instantiate failed: %s\n", g_last.c_str());
        return 1;
    }
    fmi2ValueReference vr[8];
    for (int i = 0; i < 8; ++i) vr[i] = V(harness::kInputNames[i]);
    const int rc = harness::run_schedule(
        in_path, out_path,
        [&](double t, double h, const double* inputs) {
            return api.SetReal(c, vr, 8, inputs) == fmi2OK && api.DoStep(c, t, h, fmi2True) == fmi2OK;
        },
        [&]() { return outputs(c); }, &g_last);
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
    guid = harness::read_attribute(argv[2], "guid");
    load_value_references(argv[2]);
    api.lib = open_library(argv[1]);
    if (!api.lib || guid.empty()) {
        std::fprintf(stderr, "cannot load %s (%s) or read the GUID of %s\n", argv[1], load_error().c_str(), argv[2]);
        return 2;
    }
#define LOAD(n)                                                                        \
    api.n = reinterpret_cast<fmi2##n##TYPE*>(find_symbol(api.lib, "fmi2" #n));         \
    if (!api.n) {                                                                      \
        std::fprintf(stderr, "missing export fmi2" #n "\n");                           \
        return 1;                                                                      \
    }
    FMI2_FUNCS(LOAD)
#undef LOAD
    if (schedule) {
        const int rc = run_schedule(argv[4], argv[5]);
        close_library(api.lib);
        return rc;
    }
    const struct {
        const char* name;
        void (*fn)();
    } tests[] = {{"normal_run", test_normal_run},       {"state_machine", test_state_machine},
                 {"set_real_checks", test_set_real_checks}, {"do_step_checks", test_do_step_checks},
                 {"divergence_rollback", test_divergence_rollback},
                 {"parameter_validation", test_parameter_validation},
                 {"instantiate_checks", test_instantiate_checks}, {"unsupported", test_unsupported},
                 {"states", test_states},               {"reset_repeats", test_reset_repeats},
                 {"variable_step_size", test_variable_step_size},
                 {"instantiate_free_1000", test_cycles},
                 {"freed_and_foreign_handles", test_freed_handles},
                 {"threads", test_threads}};
    for (const auto& t : tests) {
        const int before = g_failures;
        t.fn();
        std::printf("%s %s\n", g_failures == before ? "ok  " : "FAIL", t.name);
    }
    std::printf("%d checks, %d failures\n", g_checks, g_failures);
    close_library(api.lib);
    return g_failures == 0 ? 0 : 1;
}

// Runs an FMI 2.0 Co-Simulation FMU library on a schedule and writes its outputs bit for bit:
// the tests compile it with MinGW-w64 and run the controller's and the mission's DLLs under wine
// (tests/models/test_model_fmus_win64.py), to compare them with the Linux binaries under fmpy.
// Usage: model_runner LIBRARY GUID IN OUT
// IN, whitespace-separated, every number but the counts and value references as the 16 hex digits
// of its IEEE-754 bits:
//   integers N (vr value)*N      Integer parameters set in Initialization Mode
//   inputs N vr*N                the Real inputs of each step
//   outputs N vr*N               the Real outputs written after each step
//   steps K (t h x_1 .. x_N)*K   each step: set the inputs, fmi2DoStep(t, h)
// OUT: one line per step with the outputs (hex bits). Exit 0, or 1 with the FMU's last message.
#include <fmi2Functions.h>

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "harness_common.hpp"
#include "harness_loader.hpp"

namespace {

std::string last_message;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    last_message = message ? message : "";
}

template <class F>
F sym(harness::Library lib, const char* name) {
    return reinterpret_cast<F>(harness::find_symbol(lib, name));
}

int fail(const char* what) {
    std::fprintf(stderr, "%s: %s\n", what, last_message.c_str());
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 5) {
        std::fprintf(stderr, "usage: %s LIBRARY GUID IN OUT\n", argv[0]);
        return 2;
    }
    harness::Library lib = harness::open_library(argv[1]);
    if (!lib) {
        std::fprintf(stderr, "cannot load %s: %s\n", argv[1], harness::load_error().c_str());
        return 2;
    }
    auto instantiate = sym<fmi2InstantiateTYPE*>(lib, "fmi2Instantiate");
    auto setup = sym<fmi2SetupExperimentTYPE*>(lib, "fmi2SetupExperiment");
    auto enter = sym<fmi2EnterInitializationModeTYPE*>(lib, "fmi2EnterInitializationMode");
    auto exit_init = sym<fmi2ExitInitializationModeTYPE*>(lib, "fmi2ExitInitializationMode");
    auto set_integer = sym<fmi2SetIntegerTYPE*>(lib, "fmi2SetInteger");
    auto set_real = sym<fmi2SetRealTYPE*>(lib, "fmi2SetReal");
    auto get_real = sym<fmi2GetRealTYPE*>(lib, "fmi2GetReal");
    auto do_step = sym<fmi2DoStepTYPE*>(lib, "fmi2DoStep");
    auto free_instance = sym<fmi2FreeInstanceTYPE*>(lib, "fmi2FreeInstance");

    std::ifstream in(argv[3]);
    std::string word;
    std::size_t n = 0;
    in >> word >> n;  // integers
    std::vector<fmi2ValueReference> int_vr(n);
    std::vector<fmi2Integer> int_value(n);
    for (std::size_t i = 0; i < n; ++i) in >> int_vr[i] >> int_value[i];
    in >> word >> n;  // inputs
    std::vector<fmi2ValueReference> in_vr(n);
    for (auto& v : in_vr) in >> v;
    in >> word >> n;  // outputs
    std::vector<fmi2ValueReference> out_vr(n);
    for (auto& v : out_vr) in >> v;
    std::size_t steps = 0;
    in >> word >> steps;
    if (!in) {
        std::fprintf(stderr, "cannot read the schedule %s\n", argv[3]);
        return 2;
    }

    fmi2CallbackFunctions cb = {logger, nullptr, nullptr, nullptr, nullptr};
    fmi2Component c = instantiate("runner", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return fail("fmi2Instantiate");
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || enter(c) != fmi2OK) return fail("setup");
    if (!int_vr.empty() && set_integer(c, int_vr.data(), int_vr.size(), int_value.data()) != fmi2OK)
        return fail("fmi2SetInteger");
    if (exit_init(c) != fmi2OK) return fail("fmi2ExitInitializationMode");

    std::FILE* out = std::fopen(argv[4], "w");
    if (!out) return 2;
    std::vector<double> x(in_vr.size()), y(out_vr.size());
    for (std::size_t k = 0; k < steps; ++k) {
        std::string t_hex, h_hex;
        in >> t_hex >> h_hex;
        for (double& v : x) {
            in >> word;
            v = harness::from_bits(word);
        }
        if (!x.empty() && set_real(c, in_vr.data(), in_vr.size(), x.data()) != fmi2OK) return fail("fmi2SetReal");
        if (do_step(c, harness::from_bits(t_hex), harness::from_bits(h_hex), fmi2True) != fmi2OK)
            return fail("fmi2DoStep");
        if (get_real(c, out_vr.data(), out_vr.size(), y.data()) != fmi2OK) return fail("fmi2GetReal");
        for (std::size_t i = 0; i < y.size(); ++i)
            std::fprintf(out, "%016llx%c", static_cast<unsigned long long>(harness::bits(y[i])),
                         i + 1 < y.size() ? ' ' : '\n');
    }
    std::fclose(out);
    free_instance(c);
    harness::close_library(lib);
    return 0;
}

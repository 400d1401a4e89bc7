// Native timing of the FMU's calls (no Python in the loop): dlopens AUV6DOF.so, instantiates it
// with the GUID of modelDescription.xml and times, best of 5 repeats:
//   ns_per_step   fmi2DoStep of h with held inputs (tau.X, tau.N, the current: names from the XML)
//   ns_per_call   fmi2GetReal of one output, the cheapest call: the fixed cost every call pays
//                 (handle lookup, state check, exception firewall)
// Used by benchmarks/bench_fmu.py. Usage: bench_dostep AUV6DOF.so modelDescription.xml [steps] [h]
#include <dlfcn.h>
#include <fmi2FunctionTypes.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "harness_common.hpp"

namespace {
void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    std::fprintf(stderr, "FMU: %s\n", message);
}

double ns_since(std::chrono::steady_clock::time_point t0, long n) {
    const auto t1 = std::chrono::steady_clock::now();
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(n);
}
}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s AUV6DOF.so modelDescription.xml [steps] [h]\n", argv[0]);
        return 2;
    }
    const long steps = argc > 3 ? std::atol(argv[3]) : 100000;
    const double h = argc > 4 ? std::atof(argv[4]) : 0.01;
    const std::string guid = harness::read_attribute(argv[2], "guid");
    harness::ValueReferences vrs;
    vrs.load(argv[2]);
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib || guid.empty()) {
        std::fprintf(stderr, "dlopen: %s, or no GUID in %s\n", lib ? "" : dlerror(), argv[2]);
        return 2;
    }
    auto inst = reinterpret_cast<fmi2InstantiateTYPE*>(dlsym(lib, "fmi2Instantiate"));
    auto setup = reinterpret_cast<fmi2SetupExperimentTYPE*>(dlsym(lib, "fmi2SetupExperiment"));
    auto enter = reinterpret_cast<fmi2EnterInitializationModeTYPE*>(dlsym(lib, "fmi2EnterInitializationMode"));
    auto exit_ = reinterpret_cast<fmi2ExitInitializationModeTYPE*>(dlsym(lib, "fmi2ExitInitializationMode"));
    auto set_real = reinterpret_cast<fmi2SetRealTYPE*>(dlsym(lib, "fmi2SetReal"));
    auto get_real = reinterpret_cast<fmi2GetRealTYPE*>(dlsym(lib, "fmi2GetReal"));
    auto do_step = reinterpret_cast<fmi2DoStepTYPE*>(dlsym(lib, "fmi2DoStep"));
    auto free_ = reinterpret_cast<fmi2FreeInstanceTYPE*>(dlsym(lib, "fmi2FreeInstance"));
    fmi2CallbackFunctions cb = {logger, nullptr, nullptr, nullptr, nullptr};
    const fmi2ValueReference in[4] = {vrs("tau.X"), vrs("tau.N"), vrs("current.speed"), vrs("current.direction")};
    const fmi2ValueReference out = vrs("eta.x");
    double best_step = 1e300, best_call = 1e300;
    for (int rep = 0; rep < 5; ++rep) {
        fmi2Component c = inst("bench", fmi2CoSimulation, guid.c_str(), "", &cb, fmi2False, fmi2False);
        if (!c) return 1;
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        enter(c);
        exit_(c);
        const double v[4] = {235.0, 500.0, 0.26, 0.87};
        set_real(c, in, 4, v);
        auto t0 = std::chrono::steady_clock::now();
        for (long k = 0; k < steps; ++k) {
            if (do_step(c, static_cast<double>(k) * h, h, fmi2True) != fmi2OK) return 1;
        }
        best_step = std::min(best_step, ns_since(t0, steps));
        double y = 0.0, sum = 0.0;
        t0 = std::chrono::steady_clock::now();
        for (long k = 0; k < 10 * steps; ++k) {
            if (get_real(c, &out, 1, &y) != fmi2OK) return 1;
            sum += y;
        }
        best_call = std::min(best_call, ns_since(t0, 10 * steps));
        if (sum != sum) return 1;  // keeps the loop
        free_(c);
    }
    std::printf("ns_per_step %.1f\nns_per_call %.1f\n", best_step, best_call);
    dlclose(lib);
    return 0;
}

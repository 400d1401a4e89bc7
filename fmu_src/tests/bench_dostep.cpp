// Native timing of fmi2DoStep (no Python in the loop): dlopens AUV6DOF.so and runs steps of h
// with held inputs. Used by benchmarks/bench_fmu.py. Prints "ns_per_step <min over repeats>".
// Usage: bench_dostep AUV6DOF.so GUID [steps] [h]
#include <dlfcn.h>
#include <fmi2FunctionTypes.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>

namespace {
void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    std::fprintf(stderr, "FMU: %s\n", message);
}
}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s AUV6DOF.so GUID [steps] [h]\n", argv[0]);
        return 2;
    }
    const long steps = argc > 3 ? std::atol(argv[3]) : 100000;
    const double h = argc > 4 ? std::atof(argv[4]) : 0.01;
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        std::fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    auto inst = reinterpret_cast<fmi2InstantiateTYPE*>(dlsym(lib, "fmi2Instantiate"));
    auto setup = reinterpret_cast<fmi2SetupExperimentTYPE*>(dlsym(lib, "fmi2SetupExperiment"));
    auto enter = reinterpret_cast<fmi2EnterInitializationModeTYPE*>(dlsym(lib, "fmi2EnterInitializationMode"));
    auto exit_ = reinterpret_cast<fmi2ExitInitializationModeTYPE*>(dlsym(lib, "fmi2ExitInitializationMode"));
    auto set_real = reinterpret_cast<fmi2SetRealTYPE*>(dlsym(lib, "fmi2SetReal"));
    auto do_step = reinterpret_cast<fmi2DoStepTYPE*>(dlsym(lib, "fmi2DoStep"));
    auto free_ = reinterpret_cast<fmi2FreeInstanceTYPE*>(dlsym(lib, "fmi2FreeInstance"));
    fmi2CallbackFunctions cb = {logger, nullptr, nullptr, nullptr, nullptr};
    double best = 1e300;
    for (int rep = 0; rep < 5; ++rep) {
        fmi2Component c = inst("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) return 1;
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        enter(c);
        exit_(c);
        const fmi2ValueReference vr[4] = {0, 5, 6, 7};  // tau.X, tau.N, current.speed, current.direction
        const double v[4] = {235.0, 500.0, 0.26, 0.87};
        set_real(c, vr, 4, v);
        const auto t0 = std::chrono::steady_clock::now();
        for (long k = 0; k < steps; ++k) {
            if (do_step(c, static_cast<double>(k) * h, h, fmi2True) != fmi2OK) return 1;
        }
        const auto t1 = std::chrono::steady_clock::now();
        const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(steps);
        if (ns < best) best = ns;
        free_(c);
    }
    std::printf("ns_per_step %.1f\n", best);
    dlclose(lib);
    return 0;
}

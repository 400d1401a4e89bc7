// Native timing of the controller FMU's step (no Python in the loop): dlopens AUVController.so,
// grows the rule base to max_rules with random inputs (a rule a step), then times fmi2SetReal of
// the 30 inputs + fmi2DoStep at h = 0.01 s on inputs near a path. Used by
// benchmarks/bench_controller_fmu.py. Prints "ns_per_step <min over repeats> cpu_ns_per_step <min>
// rules <n>" (wall time, and the CPU time of the process, robust to other processes on the cores).
// Usage: bench_controller_step AUVController.so GUID VR_MAX_RULES VR_N_RULES RULES [steps]
// (the 30 inputs are the value references 0..29: eta, nu, eta_d, eta_d_dot, eta_d_ddot)
#include <dlfcn.h>
#include <fmi2FunctionTypes.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <cstdlib>
#include <random>

namespace {
void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    std::fprintf(stderr, "FMU: %s\n", message);
}
}  // namespace

int main(int argc, char** argv) {
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s AUVController.so GUID VR_MAX_RULES VR_N_RULES RULES [steps]\n", argv[0]);
        return 2;
    }
    const fmi2ValueReference vr_max = static_cast<fmi2ValueReference>(std::atol(argv[3]));
    const fmi2ValueReference vr_rules = static_cast<fmi2ValueReference>(std::atol(argv[4]));
    const int rules = std::atoi(argv[5]);
    const long steps = argc > 6 ? std::atol(argv[6]) : 20000;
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
    auto set_int = reinterpret_cast<fmi2SetIntegerTYPE*>(dlsym(lib, "fmi2SetInteger"));
    auto get_int = reinterpret_cast<fmi2GetIntegerTYPE*>(dlsym(lib, "fmi2GetInteger"));
    auto do_step = reinterpret_cast<fmi2DoStepTYPE*>(dlsym(lib, "fmi2DoStep"));
    auto free_ = reinterpret_cast<fmi2FreeInstanceTYPE*>(dlsym(lib, "fmi2FreeInstance"));
    fmi2CallbackFunctions cb = {logger, nullptr, nullptr, nullptr, nullptr};
    fmi2ValueReference in_vr[30];
    for (int i = 0; i < 30; ++i) in_vr[i] = static_cast<fmi2ValueReference>(i);
    // inputs near a path at cruise (the shape of benchmarks/bench_controllers.py's)
    std::mt19937_64 rng(0);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    const int n_inputs = 2000;
    static double path[n_inputs][30];
    const double pose_scale[6] = {50, 50, 10, 0.1, 0.1, 3};
    const double ref_scale[6] = {1, 1, 1, 0.05, 0.05, 0.05};
    for (auto& x : path) {
        for (int i = 0; i < 6; ++i) {
            x[i] = uniform(rng) * pose_scale[i];
            x[6 + i] = (i == 0 ? 2.0 : 0.0) + 0.05 * normal(rng);
            x[12 + i] = x[i] + 0.2 * normal(rng) * ref_scale[i];
            x[18 + i] = (i == 0 ? 2.0 : 0.0) + 0.05 * normal(rng);
            x[24 + i] = 0.01 * normal(rng);
        }
    }
    double best = 1e300, best_cpu = 1e300;
    fmi2Integer n_rules = 0;
    for (int rep = 0; rep < 5; ++rep) {
        fmi2Component c = inst("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) return 1;
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        enter(c);
        const fmi2Integer cap = rules;
        set_int(c, &vr_max, 1, &cap);
        if (exit_(c) != fmi2OK) return 1;
        double t = 0.0;
        const double h = 0.01;
        for (int k = 0; k < rules; ++k, t += h) {  // random inputs: a rule a step
            double x[30];
            for (int i = 0; i < 30; ++i) x[i] = uniform(rng) * (i % 6 < 3 ? 2.0 : 0.3);
            set_real(c, in_vr, 30, x);
            if (do_step(c, t, h, fmi2True) != fmi2OK) return 1;
        }
        get_int(c, &vr_rules, 1, &n_rules);
        const auto t0 = std::chrono::steady_clock::now();
        const std::clock_t c0 = std::clock();
        for (long k = 0; k < steps; ++k, t += h) {
            set_real(c, in_vr, 30, path[k % n_inputs]);
            if (do_step(c, t, h, fmi2True) != fmi2OK) return 1;
        }
        const std::clock_t c1 = std::clock();
        const auto t1 = std::chrono::steady_clock::now();
        const double n = static_cast<double>(steps);
        const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / n;
        const double cpu = 1e9 * static_cast<double>(c1 - c0) / CLOCKS_PER_SEC / n;
        if (ns < best) best = ns;
        if (cpu < best_cpu) best_cpu = cpu;
        free_(c);
    }
    std::printf("ns_per_step %.1f cpu_ns_per_step %.1f rules %d\n", best, best_cpu, static_cast<int>(n_rules));
    dlclose(lib);
    return 0;
}

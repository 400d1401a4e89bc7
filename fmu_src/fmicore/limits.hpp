// The documented limits of a communication step (fmu_src/README.md, "Step limits"). The core
// refuses a step outside them (the FMI error names the limit); the binding refuses a sub-step
// parameter outside [kMinSubstep, kMaxSubstep] when the parameters are validated.
#pragma once

namespace fmicore {

/// Largest communication step h [s] one doStep accepts (one hour of simulated time).
constexpr double kMaxCommunicationStep = 3600.0;
/// Smallest and largest internal sub-step h_max [s]. RK4 on the default vehicle diverges from
/// h_max = 0.7 s on (a 3600 s step with tau.X = 1000 N, tau.N = 2000 N.m); 0.1 s keeps a 7x margin.
constexpr double kMinSubstep = 1e-6;
constexpr double kMaxSubstep = 0.1;
/// Most internal sub-steps per doStep call, ceil(h / h_max): bounds the time of one call
/// (about 0.3 s at 0.3 us per RK4 sub-step).
constexpr long kMaxSubsteps = 1000000;

/// The sub-step count of a step as a double: ceil(h / h_max), at least 1, with a relative slack of
/// 1e-12 so that h = k h_max in floating point gives k. With h and h_max inside the limits it is at
/// most 3.6e9; the caller compares it with kMaxSubsteps before converting it to an integer.
double substeps_needed(double h, double h_max);

}  // namespace fmicore

// Force-included (-include) into the FMU's sources on ARM (CMakeLists.txt, auv_options): Eigen
// fuses a*b+c into one FMA instruction itself when __ARM_FEATURE_FMA is defined (its NEON pmadd),
// whatever -ffp-contract says, while x86-64 without FMA rounds the product and the sum separately.
// arm_neon.h needs the macro for its FMA intrinsics, so it is read first and the macro undefined
// after: Eigen then takes its multiply-then-add path and every platform rounds the same operations.
#pragma once
#include <arm_neon.h>
#undef __ARM_FEATURE_FMA

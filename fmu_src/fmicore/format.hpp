// The one number formatter of the FMUs: every number in a log message, in modelDescription.xml and
// in the generated docs is written by shortest(), so 50 reads "50" and 0.1 + 0.2 reads
// "0.30000000000000004" (never "5e+01" or a rounded "0.3").
#pragma once

#include <string>

namespace fmicore {

/// The shortest text that reads back as the same double, as std::to_chars writes it (fixed or
/// scientific, whichever is shorter, fixed on a tie): "50", "0.01", "1e-06", "1e+05", "-0",
/// "5e-324", "inf", "nan".
std::string shortest(double x);

/// The integer n (a count held in a double, e.g. of sub-steps) in decimal digits.
std::string integer(double n);

namespace detail {
/// shortest() by printf and strtod alone, for standard libraries whose std::to_chars lacks
/// floating point (libc++ before 14, Apple's before macOS 13.3); gives the same text (native test).
std::string shortest_by_printf(double x);
}  // namespace detail

}  // namespace fmicore

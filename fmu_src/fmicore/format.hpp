// Number formatting shared by the FMI layers, the XML writers and the binding's messages.
#pragma once

#include <string>

namespace fmicore {

/// Shortest decimal form that reads back as the same double (like Python's repr), e.g. "0.01".
std::string shortest(double x);

/// printf-style "%g" of one double (for tolerances and other values shown approximately).
std::string fmt_g(double x, int precision = 6);

}  // namespace fmicore

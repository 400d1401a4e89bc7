#include "format.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace fmicore {

std::string detail::shortest_by_printf(double x) {
    if (std::isnan(x)) return std::signbit(x) ? "-nan" : "nan";
    if (std::isinf(x)) return x < 0 ? "-inf" : "inf";
    // the fewest significant digits that read back as x (correctly rounded by printf)
    char e_form[40];
    int digits = 1;
    for (; digits <= 17; ++digits) {
        std::snprintf(e_form, sizeof e_form, "%.*e", digits - 1, x);
        if (std::strtod(e_form, nullptr) == x) break;
    }
    // e_form is [-]d[.ddd]e(+|-)XX: its digits and decimal exponent
    const char* p = e_form;
    std::string sign;
    if (*p == '-') {
        sign = "-";
        ++p;
    }
    std::string mantissa;
    for (; *p && *p != 'e'; ++p)
        if (*p != '.') mantissa += *p;
    const int exponent = std::atoi(p + 1);
    // scientific as to_chars writes it: d[.ddd]e(+|-)XX with at least two exponent digits
    std::string sci = mantissa.substr(0, 1);
    if (mantissa.size() > 1) sci += "." + mantissa.substr(1);
    char exp_text[16];
    std::snprintf(exp_text, sizeof exp_text, "e%c%02d", exponent < 0 ? '-' : '+', std::abs(exponent));
    sci += exp_text;
    // fixed: the same digits around the decimal point; an integer is written exactly (of the
    // representations of that length to_chars takes the one closest to x, e.g.
    // "62035041097220661248", not "62035041097220660000")
    std::string fixed;
    const int n = static_cast<int>(mantissa.size());
    if (exponent >= n - 1) {  // then x is an integer (shortest digits of a non-integer have a fraction)
        char int_text[400];
        std::snprintf(int_text, sizeof int_text, "%.0f", std::fabs(x));
        fixed = int_text;
    } else if (exponent >= 0) {
        fixed = mantissa.substr(0, static_cast<std::size_t>(exponent + 1)) + "." +
                mantissa.substr(static_cast<std::size_t>(exponent + 1));
    } else {
        fixed = "0." + std::string(static_cast<std::size_t>(-exponent - 1), '0') + mantissa;
    }
    return sign + (fixed.size() <= sci.size() ? fixed : sci);
}

std::string shortest(double x) {
#if defined(__cpp_lib_to_chars) && __cpp_lib_to_chars >= 201611L
    char buf[32];  // the longest shortest form, e.g. "-2.2250738585072014e-308", has 24
    const std::to_chars_result r = std::to_chars(buf, buf + sizeof buf, x);
    return std::string(buf, r.ptr);
#else
    return detail::shortest_by_printf(x);
#endif
}

std::string integer(double n) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0f", n);
    return buf;
}

}  // namespace fmicore

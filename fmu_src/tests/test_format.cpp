// Native test of fmicore's number formatter (ctest fmicore_format): shortest() writes what
// std::to_chars writes (the shortest text that reads back as the same double, fixed or scientific
// whichever is shorter), for the values the FMUs log and for a seeded sample of every kind of
// double; the printf fallback for standard libraries without floating-point to_chars gives the
// same text; integer() writes counts in plain digits.
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "../fmicore/format.hpp"
#include "harness_common.hpp"

namespace {

using fmicore::shortest;

void test_known_values() {
    const struct {
        double x;
        const char* text;
    } cases[] = {{50.0, "50"},
                 {20.0, "20"},
                 {3600.0, "3600"},
                 {53400.0, "53400"},
                 {100000.0, "1e+05"},
                 {1e3, "1000"},
                 {0.01, "0.01"},
                 {0.001, "0.001"},
                 {1e-6, "1e-06"},
                 {1e-9, "1e-09"},
                 {0.1, "0.1"},
                 {0.1 + 0.2, "0.30000000000000004"},
                 {1.0 + 1e-15, "1.000000000000001"},
                 {5443.4, "5443.4"},
                 {-48.5, "-48.5"},
                 {0.0, "0"},
                 {-0.0, "-0"},
                 {5e-324, "5e-324"},
                 {DBL_MIN, "2.2250738585072014e-308"},
                 {DBL_MAX, "1.7976931348623157e+308"},
                 {1e308, "1e+308"},
                 {123456789012.0, "123456789012"},
                 {1.5e300, "1.5e+300"},
                 {std::numeric_limits<double>::infinity(), "inf"},
                 {-std::numeric_limits<double>::infinity(), "-inf"},
                 {std::numeric_limits<double>::quiet_NaN(), "nan"}};
    for (const auto& c : cases) {
        HCHECK(shortest(c.x) == c.text, "shortest(%.17g) = %s, expected %s", c.x, shortest(c.x).c_str(), c.text);
        HCHECK(fmicore::detail::shortest_by_printf(c.x) == c.text, "shortest_by_printf(%.17g) = %s, expected %s",
               c.x, fmicore::detail::shortest_by_printf(c.x).c_str(), c.text);
    }
    HCHECK(fmicore::integer(20000000.0) == "20000000", "integer: %s", fmicore::integer(20000000.0).c_str());
    HCHECK(fmicore::integer(1.0) == "1", "integer: %s", fmicore::integer(1.0).c_str());
    HCHECK(fmicore::integer(3.6e9) == "3600000000", "integer: %s", fmicore::integer(3.6e9).c_str());
}

// The same text from both ways, and it reads back as x.
void check(double x) {
    const std::string a = shortest(x), b = fmicore::detail::shortest_by_printf(x);
    HCHECK(a == b, "%.17g: to_chars %s, printf fallback %s", x, a.c_str(), b.c_str());
    if (std::isfinite(x)) {
        const double back = std::strtod(a.c_str(), nullptr);
        HCHECK(std::memcmp(&back, &x, sizeof x) == 0, "%s reads back as %.17g, not %.17g", a.c_str(), back, x);
    }
}

void test_sample() {
    for (int e = -323; e <= 308; ++e) check(std::pow(10.0, e));
    for (int k = -30000; k <= 30000; ++k) check(static_cast<double>(k));
    for (int k = 0; k <= 20000; ++k) {
        check(k / 100.0);
        check(k / 1000.0);
        check(k * 0.01);  // the times an importer accumulates
    }
    std::mt19937_64 rng(20260);  // seeded: every bit pattern that is a number, subnormals included
    for (int i = 0; i < 100000; ++i) {
        const std::uint64_t bits = rng();
        double x;
        std::memcpy(&x, &bits, sizeof x);
        if (!std::isnan(x)) check(x);
    }
    std::uniform_real_distribution<double> u(-1e4, 1e4);
    for (int i = 0; i < 50000; ++i) check(u(rng));
}

}  // namespace

int main() {
#if !(defined(__cpp_lib_to_chars) && __cpp_lib_to_chars >= 201611L)
    std::printf("note: this standard library has no floating-point std::to_chars; shortest() is the fallback\n");
#endif
    const harness::Test tests[] = {{"known_values", test_known_values}, {"sample", test_sample}};
    return harness::run_all(tests);
}

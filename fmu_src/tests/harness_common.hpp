// What the native harnesses share: the check counter and macro, substring tests, reading one
// attribute of modelDescription.xml, and the test-table runner.
#pragma once

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace harness {

inline int failures = 0, checks = 0;

#define HCHECK(cond, ...)                                               \
    do {                                                                \
        ++harness::checks;                                              \
        if (!(cond)) {                                                  \
            ++harness::failures;                                        \
            std::printf("FAIL line %d: %s: ", __LINE__, #cond);         \
            std::printf(__VA_ARGS__);                                   \
            std::printf("\n");                                          \
        }                                                               \
    } while (0)

inline bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// The value of the first attribute `name="..."` in the file, or "".
inline std::string read_attribute(const char* xml_path, const std::string& name) {
    std::ifstream f(xml_path);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string x = ss.str();
    const std::string key = name + "=\"";
    const std::size_t p = x.find(key);
    if (p == std::string::npos) return "";
    const std::size_t e = x.find('"', p + key.size());
    return x.substr(p + key.size(), e - p - key.size());
}

struct Test {
    const char* name;
    void (*fn)();
};

/// Runs the tests, prints one line each and the totals; returns the process exit code.
template <std::size_t N>
int run_all(const Test (&tests)[N]) {
    for (const Test& t : tests) {
        const int before = failures;
        t.fn();
        std::printf("%s %s\n", failures == before ? "ok  " : "FAIL", t.name);
    }
    std::printf("%d checks, %d failures\n", checks, failures);
    return failures == 0 ? 0 : 1;
}

}  // namespace harness

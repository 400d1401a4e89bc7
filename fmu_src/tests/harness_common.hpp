// What the native harnesses share: the check counter and macro, substring tests, reading one
// attribute and the value references of modelDescription.xml, the foreign handles and the threaded
// life-cycle run of the freed-handle checks, the test-table runner and the --schedule agreement run.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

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

/// Value references by variable name, read from the modelDescription.xml the harness is given
/// (both versions write `name="..." valueReference="..."` on one element), so the harnesses take
/// the numbering from the table instead of repeating it.
class ValueReferences {
public:
    void load(const char* xml_path) {
        std::ifstream f(xml_path);
        std::stringstream ss;
        ss << f.rdbuf();
        const std::string x = ss.str();
        const std::string name_key = " name=\"", vr_key = "\" valueReference=\"";
        for (std::size_t p = x.find(name_key); p != std::string::npos; p = x.find(name_key, p + 1)) {
            const std::size_t a = p + name_key.size(), e = x.find('"', a);
            if (e == std::string::npos || x.compare(e, vr_key.size(), vr_key) != 0) continue;
            const std::size_t open = x.rfind('<', p);
            Entry entry;
            entry.tag = x.substr(open + 1, p - open - 1);
            entry.name = x.substr(a, e - a);
            entry.vr = static_cast<std::uint32_t>(std::strtoul(x.c_str() + e + vr_key.size(), nullptr, 10));
            entries_.push_back(entry);
        }
    }
    /// The value reference of `name`; a name the XML lacks ends the harness (exit 2).
    std::uint32_t operator()(const std::string& name) const {
        for (const Entry& e : entries_)
            if (e.name == name) return e.vr;
        std::fprintf(stderr, "modelDescription.xml has no variable %s\n", name.c_str());
        std::exit(2);
    }
    /// The value references of the elements with that tag, in XML order (FMI 3.0: "Float64", ...).
    std::vector<std::uint32_t> of_tag(const std::string& tag) const {
        std::vector<std::uint32_t> out;
        for (const Entry& e : entries_)
            if (e.tag == tag) out.push_back(e.vr);
        return out;
    }

private:
    struct Entry {
        std::string tag, name;
        std::uint32_t vr = 0;
    };
    std::vector<Entry> entries_;
};

/// The eight inputs in the order of the --schedule lines, and the 18 outputs.
inline const char* const kInputNames[8] = {"tau.X", "tau.Y", "tau.Z", "tau.K", "tau.M", "tau.N",
                                           "current.speed", "current.direction"};
inline const char* const kOutputNames[18] = {"eta.x", "eta.y", "eta.z", "eta.phi", "eta.theta", "eta.psi",
                                             "nu.u", "nu.v", "nu.w", "nu.p", "nu.q", "nu.r",
                                             "nu_dot.u", "nu_dot.v", "nu_dot.w", "nu_dot.p", "nu_dot.q", "nu_dot.r"};

/// Passes dead(handle, what) pointers that were never an instance of the FMU: addresses of a
/// stack and a heap object, an unmapped address, an odd number.
template <class Dead>
void for_foreign_handles(Dead dead) {
    int local = 0;
    std::vector<double> heap(64, 1.0);
    dead(static_cast<void*>(&local), "address of a stack object");
    dead(static_cast<void*>(heap.data()), "address of a heap object");
    dead(reinterpret_cast<void*>(static_cast<std::uintptr_t>(16)), "unmapped address");
    dead(reinterpret_cast<void*>(static_cast<std::uintptr_t>(3)), "an odd number");
}

/// Instances that live, step and die in `threads` threads at once (FMI allows one instance per
/// thread), `cycles` each. life(seed, handle) makes, steps and frees one instance, sets handle and
/// returns how many of its statuses were unexpected; after each, stale(handle) calls through one
/// of the thread's freed handles and returns whether that was refused. Returns the number of
/// unexpected outcomes.
template <class Handle, class Life, class Stale>
int run_threads(int threads, int cycles, Life life, Stale stale) {
    std::atomic<int> bad{0};
    auto worker = [&](int seed) {
        std::vector<Handle> freed;
        for (int k = 0; k < cycles; ++k) {
            Handle handle{};
            bad += life(seed, handle);
            if (!handle) continue;
            freed.push_back(handle);
            bad += stale(freed[static_cast<std::size_t>(k * 7 + seed) % freed.size()]) ? 0 : 1;
        }
    };
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(worker, i + 1);
    for (std::thread& th : pool) th.join();
    return bad.load();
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

inline std::uint64_t bits(double x) {
    std::uint64_t b;
    std::memcpy(&b, &x, sizeof b);
    return b;
}

inline double from_bits(const std::string& hex) {
    const std::uint64_t b = std::strtoull(hex.c_str(), nullptr, 16);
    double x;
    std::memcpy(&x, &b, sizeof x);
    return x;
}

/// The agreement run (--schedule IN OUT) of an initialized instance: IN has one line per step
/// "h tau.X .. tau.N current.speed current.direction", OUT gets one line per communication point
/// (t0 first) with the 18 outputs, every number as the 16 hex digits of its IEEE-754 bits.
/// step(t, h, inputs[8]) sets the inputs and steps (false on failure, message in *last);
/// outputs() returns the 18 outputs. Returns the process exit code.
template <class Step, class Outputs>
int run_schedule(const char* in_path, const char* out_path, Step step, Outputs outputs, const std::string* last) {
    std::ifstream in(in_path);
    std::FILE* out = std::fopen(out_path, "w");
    if (!in || !out) {
        std::fprintf(stderr, "cannot open %s or %s\n", in_path, out_path);
        if (out) std::fclose(out);
        return 2;
    }
    const auto write_outputs = [&]() {
        const std::vector<double> y = outputs();
        for (std::size_t i = 0; i < y.size(); ++i)
            std::fprintf(out, "%016llx%c", static_cast<unsigned long long>(bits(y[i])), i + 1 < y.size() ? ' ' : '\n');
    };
    write_outputs();
    double t = 0.0;
    std::string line;
    int steps = 0, status = 0;
    while (std::getline(in, line)) {
        std::istringstream fields(line);
        std::string word;
        std::vector<double> v;
        while (fields >> word) v.push_back(from_bits(word));
        if (v.empty()) continue;
        if (v.size() != 9) {
            std::fprintf(stderr, "%s: line %d has %zu numbers, expected 9\n", in_path, steps + 1, v.size());
            status = 2;
            break;
        }
        if (!step(t, v[0], v.data() + 1)) {
            std::fprintf(stderr, "step %d at t = %.17g failed: %s\n", steps, t, last->c_str());
            status = 1;
            break;
        }
        t += v[0];
        ++steps;
        write_outputs();
    }
    std::fclose(out);
    std::printf("%d steps\n", steps);
    return status;
}

}  // namespace harness

// Generic description of an FMI 2.0 Co-Simulation FMU: its variable table, units and capabilities.
// Knows nothing of any particular model. The table exists once, in the binding's code; the .so
// uses it at run time and the build-time tool writes modelDescription.xml from the same table.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace fmi2cs {

enum class Type { Real, Boolean };
enum class Causality { parameter, input, output };
enum class Variability { fixed, tunable, continuous };
enum class Initial { none, exact, calculated };

const char* to_string(Type t);
const char* to_string(Causality c);
const char* to_string(Variability v);
const char* to_string(Initial i);

struct Variable {
    unsigned vr = 0;
    std::string name;
    Type type = Type::Real;
    Causality causality = Causality::parameter;
    Variability variability = Variability::fixed;
    Initial initial = Initial::none;
    std::string unit;          ///< Real only; empty for none
    std::string display_unit;  ///< Real only; empty for none
    std::string description;
    double start = 0.0;        ///< used when initial is exact or for inputs
    /// Initial unknowns: indices (0-based, into the table) of the knowns this output depends on at
    /// initialization; depends_on_all = true writes no dependencies attribute (all knowns).
    bool depends_on_all = true;
    std::vector<std::size_t> initial_dependencies;

    bool has_start() const { return causality == Causality::input || initial == Initial::exact; }
};

struct DisplayUnit {
    std::string name;
    double factor = 1.0;
    double offset = 0.0;
};

/// A unit with the exponents of its SI base units (FMI 2.0 BaseUnit).
struct Unit {
    std::string name;
    int kg = 0, m = 0, s = 0, A = 0, K = 0, mol = 0, cd = 0, rad = 0;
    std::vector<DisplayUnit> display_units;
};

struct LogCategory {
    std::string name;
    std::string description;
};

struct DefaultExperiment {
    double start_time = 0.0;
    double stop_time = 1.0;
    double tolerance = 1e-6;
    double step_size = 1e-3;
};

struct ModelInfo {
    std::string model_identifier;
    std::string model_name;
    std::string description;
    std::string author;
    std::string version;
    std::string generation_tool;
    std::string license;
    std::vector<Unit> units;
    std::vector<LogCategory> log_categories;
    std::vector<Variable> variables;
    DefaultExperiment experiment;
    bool can_handle_variable_step = true;
    bool can_get_and_set_state = true;
    bool can_serialize_state = true;
    std::vector<std::string> source_files;  ///< <SourceFiles> of <CoSimulation>, relative to sources/
};

/// The FMU's GUID: two FNV-1a 64-bit hashes of the model identifier, the FMI version and the
/// ordered (vr, name, type, causality, variability, unit) of every variable, shown as a UUID.
std::string interface_guid(const ModelInfo& info);

/// FNV-1a 64-bit hash of a byte range (also the checksum of serialized FMU states).
unsigned long long fnv1a64(const void* data, std::size_t size,
                           unsigned long long basis = 14695981039346656037ULL);

/// Writes modelDescription.xml for the table (FMI 2.0 Co-Simulation).
std::string model_description_xml(const ModelInfo& info);

}  // namespace fmi2cs

// Version-neutral description of a Co-Simulation FMU: its variable table, units and capabilities.
// Knows nothing of any particular model nor of an FMI version. The table exists once, in the
// binding's code; each FMU binary uses it at run time and the build-time tool writes both the
// FMI 2.0 and the FMI 3.0 modelDescription.xml from the same table (fmi2cs/, fmi3cs/).
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace fmicore {

/// Variable types: Float64 (FMI 2.0 "Real"), Boolean, Int32 (FMI 2.0 "Integer") and String. The
/// names per version are in type_name().
enum class Type { Float64, Boolean, Int32, String };
enum class FmiVersion { v2, v3 };
enum class Causality { parameter, input, output };
enum class Variability { fixed, tunable, discrete, continuous };
enum class Initial { none, exact, calculated };

/// "Real"/"Boolean"/"Integer"/"String" for FMI 2.0, "Float64"/"Boolean"/"Int32"/"String" for FMI 3.0.
const char* type_name(Type t, FmiVersion version);
/// "2.0" or "3.0".
const char* to_string(FmiVersion version);
const char* to_string(Causality c);
const char* to_string(Variability v);
const char* to_string(Initial i);

struct Variable {
    unsigned vr = 0;
    std::string name;
    Type type = Type::Float64;
    Causality causality = Causality::parameter;
    Variability variability = Variability::fixed;
    Initial initial = Initial::none;
    std::string unit;          ///< Float64 only; empty for none
    std::string display_unit;  ///< Float64 only; empty for none
    std::string description;
    double start = 0.0;        ///< used when initial is exact or for inputs (Int32: the integer)
    std::string start_text;    ///< the start value of a String
    /// Float64 and Int32: the bounds modelDescription.xml declares (min, max attributes), so that
    /// importers see them; the binding refuses values outside them (its own checks).
    std::optional<double> min, max;
    /// Initial unknowns: value references of the knowns this output depends on at
    /// initialization; depends_on_all = true writes no dependencies attribute (all knowns).
    bool depends_on_all = true;
    std::vector<unsigned> initial_dependencies;

    bool has_start() const { return causality == Causality::input || initial == Initial::exact; }
};

struct DisplayUnit {
    std::string name;
    double factor = 1.0;
    double offset = 0.0;
};

/// A unit with the exponents of its SI base units (BaseUnit in both FMI versions).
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
    /// The independent variable (simulation time, unit s) that FMI 3.0 requires in the model
    /// description; FMI 2.0 has none. Its value reference must differ from every variable's.
    unsigned time_vr = 0;
    std::string time_name = "time";
    DefaultExperiment experiment;
    bool can_handle_variable_step = true;
    bool can_get_and_set_state = true;
    bool can_serialize_state = true;
    /// FMI 2.0 <SourceFiles> of <CoSimulation>, relative to sources/ (FMI 3.0 lists them in
    /// sources/buildDescription.xml only)
    std::vector<std::string> source_files;
};

/// The FMU's interface hash (FMI 2.0 GUID, FMI 3.0 instantiationToken): two FNV-1a 64-bit hashes
/// of the model identifier, the FMI version and the ordered (vr, name, type name of that version,
/// causality, variability, unit, min, max) of every variable, shown as a UUID. The declared
/// bounds belong to the interface: a binary refuses what its bounds exclude.
std::string interface_guid(const ModelInfo& info, FmiVersion version);

/// Index into info.variables of the variable with value reference vr, or -1.
long index_of(const ModelInfo& info, unsigned vr);

/// FNV-1a 64-bit hash of a byte range (also the checksum of serialized FMU states).
unsigned long long fnv1a64(const void* data, std::size_t size,
                           unsigned long long basis = 14695981039346656037ULL);

/// XML text escaping (&, <, >, ", ').
std::string xml_escape(const std::string& s);

/// The sections FMI 2.0 and FMI 3.0 write alike, in schema order: <UnitDefinitions>,
/// <LogCategories> and <DefaultExperiment> (two-space indented, one line per element).
std::string xml_shared_sections(const ModelInfo& info);

/// The type-specific attributes of a variable's XML element, with a leading space each: unit,
/// displayUnit, min, max and start of a Float64, min, max and start of an Int32, start
/// ("true"/"false") of a Boolean and (FMI 2.0 only: FMI 3.0 writes a <Start> element) of a String.
std::string xml_value_attributes(const Variable& v);

/// A number as modelDescription.xml writes a value of v's type: "true"/"false" (Boolean), the
/// integer (Int32), the shortest round-trip decimal (Float64).
std::string value_text(const Variable& v, double x);
/// The start value as modelDescription.xml writes it (the text of a String); empty without one.
std::string start_text(const Variable& v);

}  // namespace fmicore

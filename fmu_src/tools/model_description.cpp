// Build-time tool: writes the FMI 2.0 modelDescription.xml from the variable table that the .so
// uses, the FMI 3.0 one (--fmi3) from the same table, or (with --markdown) the variable table as
// Markdown for the docs (checked current by ctest). One source for every model: each model's tool
// links its table, which provides fmicore::model_info() (auv6dof_model_description, ...).
// Usage: <model>_model_description OUTPUT.xml [SOURCE_FILE...] | --fmi3 OUTPUT.xml
//                                  | --markdown OUTPUT.md [CHECK_NAME]
// The source files (relative to sources/ of the FMU) are listed in <CoSimulation><SourceFiles> of
// the FMI 2.0 file; FMI 3.0 lists them in sources/buildDescription.xml only.
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "../fmi2cs/model_info.hpp"
#include "../fmi3cs/model_info.hpp"
#include "../fmicore/format.hpp"
#include "../fmicore/slave.hpp"

namespace {

// display form for the docs table (the XML uses the shortest round-trip form)
std::string num(double x) { return fmicore::fmt_g(x, 10); }

std::string lower(std::string s) {
    for (char& c : s)
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    return s;
}

// tool: this program's name; check: the ctest that compares the committed page with this output
std::string markdown(const fmi2cs::ModelInfo& info, const std::string& tool, const std::string& check) {
    std::string s = "# " + info.model_name + " variables\n\n"
                    "Generated from the variable table in `" + lower(info.model_identifier) + "/variables.cpp` by "
                    "`" + tool + " --markdown`; ctest (`" + check + "`) checks that it is "
                    "current. GUID of this interface (FMI 2.0): `" + fmi2cs::interface_guid(info) +
                    "`; instantiationToken (FMI 3.0): `" + fmi3cs::instantiation_token(info) + "`.\n\n";
    if (!info.variables_notes.empty()) s += info.variables_notes + "\n\n";
    s += "| vr | name | type | causality | variability | unit | start | description |\n"
         "|---:|---|---|---|---|---|---:|---|\n";
    for (const fmi2cs::Variable& v : info.variables) {
        std::string unit = v.unit;
        if (!v.display_unit.empty()) unit += " (display " + v.display_unit + ")";
        const std::string start = v.type == fmi2cs::Type::Float64 && v.has_start() ? num(v.start) : fmicore::start_text(v);
        s += "| " + std::to_string(v.vr) + " | `" + v.name + "` | " + fmi2cs::type_name(v.type, fmicore::FmiVersion::v2) + " | " +
             fmi2cs::to_string(v.causality) + " | " + fmi2cs::to_string(v.variability) + " | " + unit + " | " +
             start + " | " + v.description + " |\n";
    }
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    const bool md = (argc == 3 || argc == 4) && std::string(argv[1]) == "--markdown";
    const bool fmi3 = argc == 3 && std::string(argv[1]) == "--fmi3";
    if (argc < 2 || (!md && !fmi3 && std::string(argv[1]).rfind("--", 0) == 0)) {
        std::fprintf(stderr, "usage: %s OUTPUT.xml [SOURCE_FILE...] | --fmi3 OUTPUT.xml | --markdown OUTPUT.md [CHECK_NAME]\n",
                     argv[0]);
        return 2;
    }
    const char* path = md || fmi3 ? argv[2] : argv[1];
    try {
        fmi2cs::ModelInfo info = fmicore::model_info();
        if (!md && !fmi3) info.source_files.assign(argv + 2, argv + argc);
        std::string tool = argv[0];
        const std::size_t slash = tool.find_last_of("/\\");
        if (slash != std::string::npos) tool = tool.substr(slash + 1);
        const std::string check = md && argc == 4 ? argv[3] : "variables_md_current";
        const std::string text = md     ? markdown(info, tool, check)
                                 : fmi3 ? fmi3cs::model_description_xml(info)
                                        : fmi2cs::model_description_xml(info);
        std::ofstream out(path, std::ios::binary);
        out << text;
        out.close();
        if (!out) {
            std::fprintf(stderr, "cannot write %s\n", path);
            return 1;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}

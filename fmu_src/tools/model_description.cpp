// Build-time tool: writes the FMI 2.0 modelDescription.xml from the variable table that the
// binary uses, the FMI 3.0 one (--fmi3) from the same table, or (with --markdown) the variable
// table as Markdown for the docs (checked current by ctest). Knows no particular model: it takes
// the table of the binding it is linked with (fmicore::model_info()), so each model's tool is this
// source linked with that model's table.
// Usage: <model>_model_description OUTPUT.xml [SOURCE_FILE...] | --fmi3 OUTPUT.xml | --markdown OUTPUT.md
// The source files (relative to sources/ of the FMU) are listed in <CoSimulation><SourceFiles> of
// the FMI 2.0 file; FMI 3.0 lists them in sources/buildDescription.xml only.
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "../fmi2cs/model_info.hpp"
#include "../fmi3cs/model_info.hpp"
#include "../fmicore/slave.hpp"

namespace {

// The tool's own name (argv[0] without folder and .exe), as the Markdown says how it was made.
std::string tool_name(const char* argv0) {
    std::string s = argv0;
    const std::size_t slash = s.find_last_of("/\\");
    if (slash != std::string::npos) s.erase(0, slash + 1);
    if (s.size() > 4 && s.compare(s.size() - 4, 4, ".exe") == 0) s.erase(s.size() - 4);
    return s;
}

// a table cell's text: '|' escaped, so a description like "(times |u_r|)" stays in its cell
std::string cell(const std::string& text) {
    std::string out;
    for (char c : text) {
        if (c == '|') out += '\\';
        out += c;
    }
    return out;
}

std::string markdown(const fmi2cs::ModelInfo& info, const std::string& tool) {
    std::string s = "# " + info.model_identifier + " variables\n\n"
                    "Generated from the variable table by `" + tool + " --markdown`; a ctest checks that it is "
                    "current. GUID of this interface (FMI 2.0): `" + fmi2cs::interface_guid(info) +
                    "`; instantiationToken (FMI 3.0): `" + fmi3cs::instantiation_token(info) +
                    "`; model version (the `version` attribute): `" + info.version + "`.\n\n"
                    "| vr | name | type | causality | variability | unit | min | max | start | description |\n"
                    "|---:|---|---|---|---|---|---:|---:|---:|---|\n";
    for (const fmi2cs::Variable& v : info.variables) {
        std::string unit = v.unit;
        if (!v.display_unit.empty()) unit += " (display " + v.display_unit + ")";
        s += "| " + std::to_string(v.vr) + " | `" + v.name + "` | " + fmi2cs::type_name(v.type, fmicore::FmiVersion::v2) + " | " +
             fmi2cs::to_string(v.causality) + " | " + fmi2cs::to_string(v.variability) + " | " + unit + " | " +
             (v.min ? fmicore::value_text(v, *v.min) : "") + " | " + (v.max ? fmicore::value_text(v, *v.max) : "") +
             " | " + cell(fmicore::start_text(v)) + " | " +
             cell(v.description) + " |\n";
    }
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    const bool md = argc == 3 && std::string(argv[1]) == "--markdown";
    const bool fmi3 = argc == 3 && std::string(argv[1]) == "--fmi3";
    if (argc < 2 || (!md && !fmi3 && std::string(argv[1]).rfind("--", 0) == 0)) {
        std::fprintf(stderr, "usage: %s OUTPUT.xml [SOURCE_FILE...] | --fmi3 OUTPUT.xml | --markdown OUTPUT.md\n",
                     argv[0]);
        return 2;
    }
    const char* path = md || fmi3 ? argv[2] : argv[1];
    try {
        fmi2cs::ModelInfo info = fmicore::model_info();
        if (!md && !fmi3) info.source_files.assign(argv + 2, argv + argc);
        const std::string text = md     ? markdown(info, tool_name(argv[0]))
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

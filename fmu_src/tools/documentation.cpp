// Build-time tool: documentation/index.html of the FMU from the model's README and the variable
// table (the same table that writes modelDescription.xml, so the page cannot drift from it). One
// source for every model: each model's tool links its table (fmicore::model_info()).
// Usage: <model>_documentation [--fmi3] README.md OUTPUT.html SECTION...
// (--fmi3: the page of the FMI 3.0 FMU: its interface facts and its variable table, time included)
// The page holds the README's top (what the model is), the "## " sections named (a name written
// "fmi3:<title>" only on the FMI 3.0 page) and the table's notes; the build, test and architecture
// sections are for developers of this repository and stay out.
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <iterator>
#include <string>
#include <vector>

#include "../fmicore/slave.hpp"
#include "markdown_html.hpp"

int main(int argc, char** argv) {
    const bool fmi3 = argc >= 2 && std::string(argv[1]) == "--fmi3";
    const int first = fmi3 ? 2 : 1;
    if (argc < first + 3) {
        std::fprintf(stderr, "usage: %s [--fmi3] README.md OUTPUT.html SECTION...\n", argv[0]);
        return 2;
    }
    const fmicore::FmiVersion version = fmi3 ? fmicore::FmiVersion::v3 : fmicore::FmiVersion::v2;
    const char* readme_path = argv[first];
    const char* out_path = argv[first + 1];
    try {
        std::ifstream in(readme_path, std::ios::binary);
        if (!in) {
            std::fprintf(stderr, "cannot read %s\n", readme_path);
            return 1;
        }
        std::stringstream readme;
        readme << in.rdbuf();
        const std::vector<fmudoc::Section> sections = fmudoc::split_sections(readme.str());
        std::string body = fmudoc::markdown_to_html(sections.front().body);
        std::vector<std::string> wanted_sections;
        for (int i = first + 2; i < argc; ++i) {
            const std::string name = argv[i];
            if (name.rfind("fmi3:", 0) == 0) {
                if (fmi3) wanted_sections.push_back(name.substr(5));
            } else {
                wanted_sections.push_back(name);
            }
        }
        for (const std::string& wanted : wanted_sections) {
            bool found = false;
            for (const fmudoc::Section& s : sections) {
                if (s.title != wanted) continue;
                body += fmudoc::markdown_to_html("## " + s.title + "\n\n" + s.body);
                found = true;
            }
            if (!found) {
                std::fprintf(stderr, "%s has no section '## %s'\n", readme_path, wanted.c_str());
                return 1;
            }
        }
        const fmicore::ModelInfo& info = fmicore::model_info();
        if (!info.variables_notes.empty()) body += fmudoc::markdown_to_html(info.variables_notes);
        body += "<h2 id=\"variable-table\">Variable table</h2>\n<p>Every variable of modelDescription.xml, in its "
                "order (value reference, name, type, causality, variability, initial, unit, start value, "
                "description), written from the same table as the XML.</p>\n";
        body += fmudoc::variable_table_html(info, version);
        std::ofstream out(out_path, std::ios::binary);
        out << fmudoc::html_page(info, version, body);
        out.close();
        if (!out) {
            std::fprintf(stderr, "cannot write %s\n", out_path);
            return 1;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}

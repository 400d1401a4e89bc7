// Build-time tool: documentation/index.html of the FMU from the model's README and the variable
// table (the same table that writes modelDescription.xml, so the page cannot drift from it).
// Usage: auv6dof_documentation [--fmi3] README.md OUTPUT.html
// (--fmi3: the page of the FMI 3.0 FMU: its interface facts and its variable table, time included)
// The page holds the README's top (what the plant is) and the sections listed below; the build,
// test and architecture sections are for developers of this repository and stay out.
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <iterator>
#include <string>
#include <vector>

#include "../auv6dof/variables.hpp"
#include "markdown_html.hpp"

namespace {

const char* const kSections[] = {"Equations", "Default vehicle: NPS AUV II", "Variables", "Capabilities",
                                 "Error behaviour"};
const char* const kFmi3Section = "FMI 3.0 twin";  // the FMI 3.0 page only: what differs there

}  // namespace

int main(int argc, char** argv) {
    const bool fmi3 = argc == 4 && std::string(argv[1]) == "--fmi3";
    if (argc != 3 && !fmi3) {
        std::fprintf(stderr, "usage: %s [--fmi3] README.md OUTPUT.html\n", argv[0]);
        return 2;
    }
    const fmicore::FmiVersion version = fmi3 ? fmicore::FmiVersion::v3 : fmicore::FmiVersion::v2;
    const char* readme_path = argv[argc - 2];
    const char* out_path = argv[argc - 1];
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
        std::vector<const char*> wanted_sections(std::begin(kSections), std::end(kSections));
        if (fmi3) wanted_sections.push_back(kFmi3Section);
        for (const char* wanted : wanted_sections) {
            bool found = false;
            for (const fmudoc::Section& s : sections) {
                if (s.title != wanted) continue;
                body += fmudoc::markdown_to_html("## " + s.title + "\n\n" + s.body);
                found = true;
            }
            if (!found) {
                std::fprintf(stderr, "%s has no section '## %s'\n", readme_path, wanted);
                return 1;
            }
        }
        const fmicore::ModelInfo& info = auv6dof::table();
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

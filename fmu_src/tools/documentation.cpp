// Build-time tool: documentation/index.html of the FMU from the model's README and the variable
// table (the same table that writes modelDescription.xml, so the page cannot drift from it).
// Usage: auv6dof_documentation README.md OUTPUT.html
// The page holds the README's top (what the plant is) and the sections listed below; the build,
// test and architecture sections are for developers of this repository and stay out.
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <string>

#include "../auv6dof/variables.hpp"
#include "markdown_html.hpp"

namespace {

const char* const kSections[] = {"Equations", "Default vehicle: NPS AUV II", "Variables", "Capabilities",
                                 "Error behaviour"};

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s README.md OUTPUT.html\n", argv[0]);
        return 2;
    }
    try {
        std::ifstream in(argv[1], std::ios::binary);
        if (!in) {
            std::fprintf(stderr, "cannot read %s\n", argv[1]);
            return 1;
        }
        std::stringstream readme;
        readme << in.rdbuf();
        const std::vector<fmudoc::Section> sections = fmudoc::split_sections(readme.str());
        std::string body = fmudoc::markdown_to_html(sections.front().body);
        for (const char* wanted : kSections) {
            bool found = false;
            for (const fmudoc::Section& s : sections) {
                if (s.title != wanted) continue;
                body += fmudoc::markdown_to_html("## " + s.title + "\n\n" + s.body);
                found = true;
            }
            if (!found) {
                std::fprintf(stderr, "%s has no section '## %s'\n", argv[1], wanted);
                return 1;
            }
        }
        const fmi2cs::ModelInfo& info = auv6dof::table();
        body += "<h2 id=\"variable-table\">Variable table</h2>\n<p>Every variable of modelDescription.xml, in its "
                "order (value reference, name, type, causality, variability, initial, unit, start value, "
                "description), written from the same table as the XML.</p>\n";
        body += fmudoc::variable_table_html(info);
        std::ofstream out(argv[2], std::ios::binary);
        out << fmudoc::html_page(info, body);
        out.close();
        if (!out) {
            std::fprintf(stderr, "cannot write %s\n", argv[2]);
            return 1;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}

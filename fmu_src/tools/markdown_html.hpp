// Generic pieces of the FMU's documentation/index.html: a converter for the Markdown subset the
// READMEs use (headings, paragraphs, nested "-" lists, pipe tables, fenced code, `code`, *em*,
// **strong**, links) and the HTML variable table written from the same fmicore::ModelInfo as
// modelDescription.xml (of either FMI version), so that the page cannot drift from the interface.
#pragma once

#include <string>
#include <vector>

#include "../fmicore/model_info.hpp"

namespace fmudoc {

/// A level-2 section ("## title") of a Markdown text; the first one (empty title) is what comes
/// before the first "## " heading.
struct Section {
    std::string title;
    std::string body;  ///< Markdown without the heading line
};

std::vector<Section> split_sections(const std::string& markdown);

/// HTML of a Markdown text. Links to absolute http(s) URLs are kept; relative links (to other
/// files of the repository, which the FMU does not hold) become their text.
std::string markdown_to_html(const std::string& markdown);

/// &, <, >, " escaped.
std::string escape(const std::string& text);

/// The variable table: one row per variable of that version's modelDescription.xml in its order
/// (vr, name, type name of the version, causality, variability, initial, unit, start,
/// description), id="variables"; for FMI 3.0 the independent variable (time) first.
std::string variable_table_html(const fmicore::ModelInfo& info, fmicore::FmiVersion version);

/// A complete HTML page: title and interface facts (FMI version, GUID or instantiationToken,
/// version) from the table, then body_html.
std::string html_page(const fmicore::ModelInfo& info, fmicore::FmiVersion version,
                      const std::string& body_html);

}  // namespace fmudoc

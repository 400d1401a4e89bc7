#include "markdown_html.hpp"

#include <cctype>
#include <cstddef>
#include <cstdio>
#include <sstream>

#include "../fmicore/format.hpp"

namespace fmudoc {

namespace {

std::vector<std::string> lines_of(const std::string& text) {
    std::vector<std::string> out;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        out.push_back(line);
    }
    return out;
}

bool starts_with(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

std::size_t indent_of(const std::string& s) {
    std::size_t n = 0;
    while (n < s.size() && s[n] == ' ') ++n;
    return n;
}

bool blank(const std::string& s) { return indent_of(s) == s.size(); }

std::string trim(const std::string& s) {
    const std::size_t a = indent_of(s);
    std::size_t b = s.size();
    while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t')) --b;
    return s.substr(a, b - a);
}

// "- item" at any indentation: the item's text, else npos.
std::size_t bullet_text_at(const std::string& s) {
    const std::size_t i = indent_of(s);
    if (i + 1 < s.size() && (s[i] == '-' || s[i] == '*') && s[i + 1] == ' ') return i + 2;
    return std::string::npos;
}

std::string slug(const std::string& title) {
    std::string out;
    for (unsigned char c : title) {
        if (std::isalnum(c)) {
            out += static_cast<char>(std::tolower(c));
        } else if ((c == ' ' || c == '-' || c == '_') && !out.empty() && out.back() != '-') {
            out += '-';
        }
    }
    while (!out.empty() && out.back() == '-') out.pop_back();
    return out;
}

// Emphasis and links in a piece of text without code spans (already escaped).
std::string spans(const std::string& s) {
    std::string out;
    std::size_t i = 0;
    while (i < s.size()) {
        if (s[i] == '[') {  // [text](target)
            const std::size_t close = s.find("](", i);
            const std::size_t end = close == std::string::npos ? close : s.find(')', close);
            if (close != std::string::npos && end != std::string::npos && s.find('[', i + 1) > close) {
                const std::string text = s.substr(i + 1, close - i - 1);
                const std::string target = s.substr(close + 2, end - close - 2);
                if (starts_with(target, "http://") || starts_with(target, "https://"))
                    out += "<a href=\"" + target + "\">" + spans(text) + "</a>";
                else
                    out += spans(text);
                i = end + 1;
                continue;
            }
        }
        if (s.compare(i, 2, "**") == 0) {
            const std::size_t end = s.find("**", i + 2);
            if (end != std::string::npos && end > i + 2) {
                out += "<strong>" + spans(s.substr(i + 2, end - i - 2)) + "</strong>";
                i = end + 2;
                continue;
            }
        }
        if (s[i] == '*' && i + 1 < s.size() && s[i + 1] != ' ' && s[i + 1] != '*') {
            const std::size_t end = s.find('*', i + 1);
            if (end != std::string::npos && s[end - 1] != ' ') {
                out += "<em>" + s.substr(i + 1, end - i - 1) + "</em>";
                i = end + 1;
                continue;
            }
        }
        out += s[i++];
    }
    return out;
}

std::string inline_html(const std::string& s) {
    std::string out, text;
    std::size_t i = 0;
    while (i < s.size()) {
        if (s[i] == '`') {
            const std::size_t end = s.find('`', i + 1);
            if (end != std::string::npos) {
                out += spans(escape(text));
                text.clear();
                out += "<code>" + escape(s.substr(i + 1, end - i - 1)) + "</code>";
                i = end + 1;
                continue;
            }
        }
        text += s[i++];
    }
    return out + spans(escape(text));
}

// Cells of a table row "| a | b |"; a '|' inside a code span does not split.
std::vector<std::string> cells(const std::string& row) {
    std::vector<std::string> out;
    std::string t = trim(row);
    if (!t.empty() && t.front() == '|') t.erase(0, 1);
    if (!t.empty() && t.back() == '|') t.pop_back();
    std::string cell;
    bool code = false;
    for (char c : t) {
        if (c == '`') code = !code;
        if (c == '|' && !code) {
            out.push_back(trim(cell));
            cell.clear();
        } else {
            cell += c;
        }
    }
    out.push_back(trim(cell));
    return out;
}

bool separator_row(const std::string& row) {
    for (const std::string& c : cells(row)) {
        if (c.empty()) return false;
        for (char ch : c)
            if (ch != '-' && ch != ':') return false;
    }
    return true;
}

class Converter {
public:
    explicit Converter(const std::vector<std::string>& lines) : l_(lines) {}

    std::string run() {
        while (i_ < l_.size()) block();
        return out_;
    }

private:
    void block() {
        const std::string& line = l_[i_];
        if (blank(line)) {
            ++i_;
        } else if (starts_with(trim(line), "```")) {
            fence();
        } else if (line[0] == '#') {
            heading();
        } else if (trim(line)[0] == '|' && i_ + 1 < l_.size() && separator_row(l_[i_ + 1])) {
            table();
        } else if (bullet_text_at(line) != std::string::npos) {
            list(indent_of(line));
        } else {
            paragraph();
        }
    }

    void fence() {
        const std::size_t indent = indent_of(l_[i_]);
        ++i_;
        out_ += "<pre><code>";
        while (i_ < l_.size() && !starts_with(trim(l_[i_]), "```")) {
            const std::string& s = l_[i_++];
            out_ += escape(s.size() >= indent ? s.substr(indent) : trim(s)) + "\n";
        }
        ++i_;
        out_ += "</code></pre>\n";
    }

    void heading() {
        const std::string& s = l_[i_++];
        std::size_t level = 0;
        while (level < s.size() && s[level] == '#') ++level;
        const std::string title = trim(s.substr(level));
        const std::string n = std::to_string(level < 6 ? level : 6);
        out_ += "<h" + n + " id=\"" + slug(title) + "\">" + inline_html(title) + "</h" + n + ">\n";
    }

    void table() {
        const std::vector<std::string> head = cells(l_[i_]);
        const std::vector<std::string> align = cells(l_[i_ + 1]);
        i_ += 2;
        auto style = [&](std::size_t k) -> std::string {
            if (k < align.size() && align[k].size() > 1 && align[k].back() == ':')
                return " style=\"text-align:right\"";
            return "";
        };
        out_ += "<table>\n<thead><tr>";
        for (std::size_t k = 0; k < head.size(); ++k) out_ += "<th" + style(k) + ">" + inline_html(head[k]) + "</th>";
        out_ += "</tr></thead>\n<tbody>\n";
        while (i_ < l_.size() && !blank(l_[i_]) && trim(l_[i_])[0] == '|') {
            const std::vector<std::string> row = cells(l_[i_++]);
            out_ += "<tr>";
            for (std::size_t k = 0; k < row.size(); ++k) out_ += "<td" + style(k) + ">" + inline_html(row[k]) + "</td>";
            out_ += "</tr>\n";
        }
        out_ += "</tbody>\n</table>\n";
    }

    // A list whose bullets sit at `indent`; deeper bullets open nested lists, deeper plain lines
    // continue the current item.
    void list(std::size_t indent) {
        out_ += "<ul>\n";
        while (i_ < l_.size()) {
            const std::string& s = l_[i_];
            const std::size_t at = bullet_text_at(s);
            if (at == std::string::npos || indent_of(s) != indent) break;
            std::string text = s.substr(at);
            ++i_;
            std::string nested;
            while (i_ < l_.size() && !blank(l_[i_]) && indent_of(l_[i_]) > indent) {
                if (bullet_text_at(l_[i_]) != std::string::npos) {
                    Converter sub(l_);
                    sub.i_ = i_;
                    sub.list(indent_of(l_[i_]));
                    nested += sub.out_;
                    i_ = sub.i_;
                } else if (starts_with(trim(l_[i_]), "```")) {
                    Converter sub(l_);
                    sub.i_ = i_;
                    sub.fence();
                    nested += sub.out_;
                    i_ = sub.i_;
                } else {
                    text += " " + trim(l_[i_++]);
                }
            }
            out_ += "<li>" + inline_html(text) + nested + "</li>\n";
            // a blank line between items of the same list keeps the list open
            if (i_ + 1 < l_.size() && blank(l_[i_]) && bullet_text_at(l_[i_ + 1]) != std::string::npos &&
                indent_of(l_[i_ + 1]) == indent)
                ++i_;
        }
        out_ += "</ul>\n";
    }

    void paragraph() {
        std::string text;
        while (i_ < l_.size() && !blank(l_[i_]) && l_[i_][0] != '#' && bullet_text_at(l_[i_]) == std::string::npos &&
               !starts_with(trim(l_[i_]), "```") && trim(l_[i_])[0] != '|') {
            if (!text.empty()) text += ' ';
            text += trim(l_[i_++]);
        }
        if (text.empty()) {  // a line no rule takes: keep it as text
            text = trim(l_[i_++]);
        }
        out_ += "<p>" + inline_html(text) + "</p>\n";
    }

    const std::vector<std::string>& l_;
    std::size_t i_ = 0;
    std::string out_;
};

}  // namespace

std::string escape(const std::string& text) {
    std::string o;
    for (char c : text) {
        switch (c) {
            case '&': o += "&amp;"; break;
            case '<': o += "&lt;"; break;
            case '>': o += "&gt;"; break;
            case '"': o += "&quot;"; break;
            default: o += c;
        }
    }
    return o;
}

std::vector<Section> split_sections(const std::string& markdown) {
    std::vector<Section> out(1);
    bool fenced = false;
    for (const std::string& line : lines_of(markdown)) {
        if (starts_with(trim(line), "```")) fenced = !fenced;
        if (!fenced && starts_with(line, "## ")) {
            out.push_back({trim(line.substr(3)), ""});
            continue;
        }
        out.back().body += line + "\n";
    }
    return out;
}

std::string markdown_to_html(const std::string& markdown) { return Converter(lines_of(markdown)).run(); }

std::string variable_table_html(const fmicore::ModelInfo& info, fmicore::FmiVersion version) {
    using fmicore::to_string;
    std::string s =
        "<table id=\"variables\">\n<thead><tr><th style=\"text-align:right\">vr</th><th>name</th><th>type</th>"
        "<th>causality</th><th>variability</th><th>initial</th><th>unit</th><th style=\"text-align:right\">start</th>"
        "<th>description</th></tr></thead>\n<tbody>\n";
    const auto row = [&s](unsigned vr, const std::string& name, const char* type, const char* causality,
                          const char* variability, const char* initial, const std::string& unit,
                          const std::string& start, const std::string& description) {
        s += "<tr><td style=\"text-align:right\">" + std::to_string(vr) + "</td><td><code>" + escape(name) +
             "</code></td><td>" + type + "</td><td>" + causality + "</td><td>" + variability + "</td><td>" +
             initial + "</td><td>" + escape(unit) + "</td><td style=\"text-align:right\">" + start + "</td><td>" +
             escape(description) + "</td></tr>\n";
    };
    if (version == fmicore::FmiVersion::v3)  // FMI 3.0: the independent variable is listed too
        row(info.time_vr, info.time_name, fmicore::type_name(fmicore::Type::Float64, version), "independent",
            "continuous", "", "s", "", "simulation time");
    for (const fmicore::Variable& v : info.variables) {
        std::string unit = v.unit;
        if (!v.display_unit.empty()) unit += " (display " + v.display_unit + ")";
        const std::string start = escape(fmicore::start_text(v));
        row(v.vr, v.name, fmicore::type_name(v.type, version), to_string(v.causality), to_string(v.variability),
            to_string(v.initial), unit, start, v.description);
    }
    return s + "</tbody>\n</table>\n";
}

std::string html_page(const fmicore::ModelInfo& info, fmicore::FmiVersion version,
                      const std::string& body_html) {
    const bool v3 = version == fmicore::FmiVersion::v3;
    std::string s = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
                    escape(info.model_name) + "</title>\n";
    s += "<style>\n"
         "body { font-family: sans-serif; max-width: 60em; margin: 1em auto; padding: 0 1em; line-height: 1.45; }\n"
         "table { border-collapse: collapse; margin: 0.5em 0; }\n"
         "th, td { border: 1px solid #bbb; padding: 0.15em 0.5em; vertical-align: top; }\n"
         "th { background: #eee; }\n"
         "code { font-family: monospace; }\n"
         "pre { background: #f4f4f4; padding: 0.5em; overflow-x: auto; }\n"
         "dl.facts dt { font-weight: bold; float: left; clear: left; width: 9em; }\n"
         "dl.facts dd { margin-left: 10em; }\n"
         "</style>\n</head>\n<body>\n";
    s += "<dl class=\"facts\">\n";
    s += "<dt>model</dt><dd>" + escape(info.model_name) + " (modelIdentifier <code>" +
         escape(info.model_identifier) + "</code>)</dd>\n";
    s += std::string("<dt>interface</dt><dd>FMI ") + fmicore::to_string(version) + " Co-Simulation</dd>\n";
    s += std::string("<dt>") + (v3 ? "instantiationToken" : "GUID") + "</dt><dd><code>" +
         fmicore::interface_guid(info, version) + "</code></dd>\n";
    s += "<dt>version</dt><dd>" + escape(info.version) + "</dd>\n";
    s += "<dt>licence</dt><dd>" + escape(info.license) + " (<a href=\"licenses/license.txt\">licenses</a>)</dd>\n";
    s += "<dt>description</dt><dd>" + escape(info.description) + "</dd>\n";
    s += "</dl>\n";
    return s + body_html + "</body>\n</html>\n";
}

}  // namespace fmudoc

// Build-time tool: writes modelDescription.xml from the variable table that the .so uses.
// Usage: auv6dof_model_description OUTPUT.xml
#include <cstdio>
#include <exception>
#include <fstream>

#include "../auv6dof/variables.hpp"

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s OUTPUT.xml\n", argv[0]);
        return 2;
    }
    try {
        const std::string xml = fmi2cs::model_description_xml(auv6dof::table());
        std::ofstream out(argv[1], std::ios::binary);
        out << xml;
        out.close();
        if (!out) {
            std::fprintf(stderr, "cannot write %s\n", argv[1]);
            return 1;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}

// Loader shim of the native harnesses: the same driver source opens the FMU library with dlopen
// (AUV6DOF.so) or, cross-compiled for Windows and run under wine, with LoadLibrary (AUV6DOF.dll).
#pragma once

#include <string>

#ifdef _WIN32
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#ifndef NOMINMAX
#define NOMINMAX
#endif
#include <windows.h>
#else
#include <dlfcn.h>
#endif

namespace harness {

using Symbol = void (*)();
#ifdef _WIN32
using Library = HMODULE;
inline Library open_library(const char* path) { return LoadLibraryA(path); }
inline Symbol find_symbol(Library lib, const char* name) {
    return reinterpret_cast<Symbol>(GetProcAddress(lib, name));
}
inline void close_library(Library lib) { FreeLibrary(lib); }
inline std::string load_error() { return "LoadLibrary error " + std::to_string(GetLastError()); }
#else
using Library = void*;
inline Library open_library(const char* path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
inline Symbol find_symbol(Library lib, const char* name) { return reinterpret_cast<Symbol>(dlsym(lib, name)); }
inline void close_library(Library lib) { dlclose(lib); }
inline std::string load_error() {
    const char* e = dlerror();
    return e ? e : "";
}
#endif

}  // namespace harness

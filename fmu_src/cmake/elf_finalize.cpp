// Runs the library's static destructors when an importer unloads it (dlclose), for the Linux
// binaries that zig builds (cmake/fmi_platform.cmake adds this file to those builds only).
//
// Why: C++ static objects register their destructors with __cxa_atexit(dtor, object, &__dso_handle).
// A GNU toolchain links crtbegin.o into every shared library, whose .fini_array entry calls
// __cxa_finalize(&__dso_handle) on unload, so glibc runs and forgets them then. zig's link of a
// shared library has no such entry: after dlclose the destructors stay in glibc's exit list and the
// process crashes in exit() calling into the unmapped library (seen under the native harness, which
// dlcloses the library before it returns). This destructor is that missing entry.
extern "C" {
void __cxa_finalize(void* dso);
extern void* __dso_handle;  // defined by the linker: an address inside this library
}

namespace {
__attribute__((destructor)) void run_static_destructors_on_unload() { __cxa_finalize(&__dso_handle); }
}  // namespace

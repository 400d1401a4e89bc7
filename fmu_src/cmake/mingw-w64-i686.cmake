# Toolchain: 32-bit Windows DLLs (binaries/win32, binaries/x86-windows) with MinGW-w64
# (Debian: g++-mingw-w64-i686-posix); see mingw-w64.cmake.
set(AUV_MINGW_TRIPLE i686-w64-mingw32)
include("${CMAKE_CURRENT_LIST_DIR}/mingw-w64.cmake")
# Doubles in SSE2 registers, as on x86-64 (not x87's 80-bit registers, whose extra precision would
# change the results' last bits); SSE2 is in every x86 CPU since 2001 and required by Windows 8 and
# newer. Eigen's fixed-size matrices are then 16-byte aligned (SSE loads fault on less), so:
# -mstackrealign: 32-bit Windows keeps the stack only 4-byte aligned, and an importer's call may
# arrive so; GCC realigns where such matrices live on the stack. -faligned-new=8: msvcrt's malloc
# (behind operator new) gives 8-byte alignment on 32-bit Windows, while GCC assumes 16; with 8,
# `new` of the instance (which holds the vehicle's matrices) takes the aligned operator new.
# Without it the harness under wine faults in the first step on an SSE load from the heap.
set(CMAKE_CXX_FLAGS_INIT "-msse2 -mfpmath=sse -mstackrealign -faligned-new=8")

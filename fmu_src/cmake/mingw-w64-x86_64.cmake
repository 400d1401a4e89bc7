# Toolchain: 64-bit Windows DLLs (binaries/win64, binaries/x86_64-windows) with MinGW-w64
# (Debian: g++-mingw-w64-x86-64-posix); see mingw-w64.cmake.
set(AUV_MINGW_TRIPLE x86_64-w64-mingw32)
include("${CMAKE_CURRENT_LIST_DIR}/mingw-w64.cmake")

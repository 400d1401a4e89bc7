// The live instances of one FMU binary, by handle: the only state its instances share.
//
// The handle an importer gets from Instantiate is not the instance's address (which the allocator
// hands out again once the instance is freed) but an odd number that is never handed out twice.
// So a handle that is not live - freed already, freed twice, or a pointer from elsewhere - is
// refused without touching any memory, also when a new instance now lives at the freed address:
// the stale handle cannot reach it. Thread-safe: instances may be created, used and freed in
// several threads (FMI forbids concurrent calls on one instance, not on different ones).
#pragma once

#include <cstddef>
#include <memory>

namespace fmicore {

struct Instance;

/// Takes ownership of a new instance and returns its handle.
void* register_instance(std::unique_ptr<Instance> instance);
/// The live instance behind a handle, or nullptr (never dereferences the handle).
Instance* find_instance(void* handle) noexcept;
/// Removes a live instance and hands it back (nullptr if the handle is not live).
std::unique_ptr<Instance> unregister_instance(void* handle) noexcept;
/// How many instances are live (for tests and diagnostics).
std::size_t live_instances() noexcept;

}  // namespace fmicore

#include "registry.hpp"

#include <atomic>
#include <cstdint>
#include <mutex>
#include <unordered_map>
#include <utility>

#include "instance.hpp"

namespace fmicore {
namespace {

struct Registry {
    std::mutex mutex;
    std::unordered_map<std::uintptr_t, std::unique_ptr<Instance>> live;
    std::uintptr_t last = 1;  // handles are odd, so no aligned address of any object equals one
};

// Constructed on first use (thread-safe), destroyed when the binary is unloaded.
Registry& registry() {
    static Registry r;
    return r;
}

// Every call looks its handle up, so the lookup is on the path of every step. Under the mutex
// it costs about 110 instructions more than the plain pointer it replaced (callgrind: 301 against
// 192 per one-value GetReal, the lock and unlock alone 55). Each thread therefore remembers its
// last hit, valid while no instance has been freed since: a free advances the epoch (under the
// mutex, before the instance is deleted), so a freed handle is never answered from a cache,
// while a master stepping one instance finds it without the lock. Handles are never reused, so
// a cached handle cannot stand for a newer instance.
std::atomic<std::uintptr_t> g_epoch{1};

struct LastHit {
    std::uintptr_t handle = 0;
    Instance* instance = nullptr;
    std::uintptr_t epoch = 0;
};
thread_local LastHit t_last_hit;

}  // namespace

void* register_instance(std::unique_ptr<Instance> instance) {
    Registry& r = registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    do {
        r.last += 2;
        if (r.last < 3) r.last = 3;  // after 2^63 instances the count wraps; live handles are skipped
    } while (r.live.count(r.last) != 0);
    r.live.emplace(r.last, std::move(instance));
    return reinterpret_cast<void*>(r.last);
}

Instance* find_instance(void* handle) noexcept {
    if (!handle) return nullptr;
    const auto h = reinterpret_cast<std::uintptr_t>(handle);
    LastHit& hit = t_last_hit;
    if (hit.handle == h && hit.epoch == g_epoch.load(std::memory_order_acquire)) return hit.instance;
    try {
        Registry& r = registry();
        const std::lock_guard<std::mutex> lock(r.mutex);
        const auto it = r.live.find(h);
        if (it == r.live.end()) return nullptr;
        hit.handle = h;
        hit.instance = it->second.get();
        hit.epoch = g_epoch.load(std::memory_order_relaxed);  // frees advance it under this mutex
        return hit.instance;
    } catch (...) {  // a mutex that cannot be locked: refuse rather than guess
        return nullptr;
    }
}

std::unique_ptr<Instance> unregister_instance(void* handle) noexcept {
    if (!handle) return nullptr;
    try {
        Registry& r = registry();
        const std::lock_guard<std::mutex> lock(r.mutex);
        const auto it = r.live.find(reinterpret_cast<std::uintptr_t>(handle));
        if (it == r.live.end()) return nullptr;
        std::unique_ptr<Instance> instance = std::move(it->second);
        r.live.erase(it);
        g_epoch.fetch_add(1, std::memory_order_release);  // no thread's last hit stands any more
        return instance;
    } catch (...) {
        return nullptr;
    }
}

std::size_t live_instances() noexcept {
    try {
        Registry& r = registry();
        const std::lock_guard<std::mutex> lock(r.mutex);
        return r.live.size();
    } catch (...) {
        return 0;
    }
}

}  // namespace fmicore

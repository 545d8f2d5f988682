#pragma once
// FNV-1a 64 (Fowler–Noll–Vo), the one byte hash of the project: the geometry hash and the
// compensation table's checksum (comp::Table) both use it, so their values are fixed by it.
#include <cstddef>
#include <cstdint>

namespace tau::kin {

inline constexpr std::uint64_t kFnv1a64Offset = 0xcbf29ce484222325ULL;  ///< 14695981039346656037
inline constexpr std::uint64_t kFnv1a64Prime = 0x100000001b3ULL;        ///< 1099511628211

/// FNV-1a 64-bit hash of `size` bytes at `data`, continuing from `seed` (the offset basis for
/// a fresh hash; a previous result to hash a sequence of ranges as one). Real-time safe.
[[nodiscard]] std::uint64_t fnv1a64(const void* data, std::size_t size,
                                    std::uint64_t seed = kFnv1a64Offset) noexcept;

}  // namespace tau::kin

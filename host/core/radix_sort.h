// LSD radix sort of 64-bit keys with a 32-bit payload, stable. Used to order
// occupied cells by Morton key: std::sort costs n log n comparisons where a
// key of b significant bits needs only ceil(b / 11) counting passes, and
// passes whose digit is the same for every key are skipped.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace qc {

// Sorts keys ascending, permuting payload alike. `scratch_*` are reused
// buffers (resized as needed) so repeated calls allocate nothing.
void radix_sort_pairs(std::vector<uint64_t>& keys, std::vector<uint32_t>& payload,
                      std::vector<uint64_t>& scratch_keys, std::vector<uint32_t>& scratch_payload);

}  // namespace qc

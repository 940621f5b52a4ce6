#include "core/radix_sort.h"

#include <algorithm>
#include <array>

namespace qc {

void radix_sort_pairs(std::vector<uint64_t>& keys, std::vector<uint32_t>& payload,
                      std::vector<uint64_t>& scratch_keys, std::vector<uint32_t>& scratch_payload) {
  const size_t n = keys.size();
  if (n < 2) return;
  if (n < 256) {  // small inputs: an index sort beats 6 counting passes
    std::vector<uint32_t> order(n);
    for (size_t i = 0; i < n; ++i) order[i] = uint32_t(i);
    std::stable_sort(order.begin(), order.end(),
                     [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
    scratch_keys.resize(n);
    scratch_payload.resize(n);
    for (size_t i = 0; i < n; ++i) {
      scratch_keys[i] = keys[order[i]];
      scratch_payload[i] = payload[order[i]];
    }
    keys.swap(scratch_keys);
    payload.swap(scratch_payload);
    return;
  }
  constexpr int kDigitBits = 11;
  constexpr int kBuckets = 1 << kDigitBits;
  constexpr int kPasses = (64 + kDigitBits - 1) / kDigitBits;
  // All histograms in one read of the keys.
  std::vector<std::array<uint32_t, kBuckets>> hist(kPasses);
  for (auto& h : hist) h.fill(0);
  for (size_t i = 0; i < n; ++i) {
    const uint64_t k = keys[i];
    for (int p = 0; p < kPasses; ++p) ++hist[p][(k >> (p * kDigitBits)) & (kBuckets - 1)];
  }
  scratch_keys.resize(n);
  scratch_payload.resize(n);
  for (int p = 0; p < kPasses; ++p) {
    auto& h = hist[p];
    // Skip a pass whose digit is constant: it would only copy.
    bool constant = false;
    for (int b = 0; b < kBuckets; ++b) {
      if (h[b] == n) constant = true;
      if (h[b]) break;
    }
    if (constant) continue;
    uint32_t sum = 0;
    for (int b = 0; b < kBuckets; ++b) {
      const uint32_t c = h[b];
      h[b] = sum;
      sum += c;
    }
    const int shift = p * kDigitBits;
    for (size_t i = 0; i < n; ++i) {
      const uint64_t k = keys[i];
      const uint32_t dst = h[(k >> shift) & (kBuckets - 1)]++;
      scratch_keys[dst] = k;
      scratch_payload[dst] = payload[i];
    }
    keys.swap(scratch_keys);
    payload.swap(scratch_payload);
  }
}

}  // namespace qc

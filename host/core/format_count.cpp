// format_count (quadcell.h): counts in messages and pictures.
#include <quadcell/quadcell.h>

#include <string>

namespace qc {

// Appends digit by digit: std::string::insert here draws a GCC 12
// -Wrestrict false positive.
std::string format_count(uint64_t n) {
  const std::string digits = std::to_string(n);
  std::string s;
  s.reserve(digits.size() + digits.size() / 3);
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) s += ',';
    s += digits[i];
  }
  return s;
}

}  // namespace qc

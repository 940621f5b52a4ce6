// Tokens, lines and numbers for the ascii readers: std::from_chars over the
// BufferedReader's window, so no iostream and no allocation per token.
#pragma once

#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <system_error>

#include "io/byte_source.h"

namespace qc::io {

// Longer tokens or lines are garbage, not meshes: refusing them bounds the
// window so a file of one endless "line" cannot take all memory.
inline constexpr size_t kMaxTokenBytes = size_t(1) << 16;
inline constexpr size_t kMaxLineBytes = size_t(16) << 20;

inline bool is_space(uint8_t c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

inline bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    char x = a[i], y = b[i];
    if (x >= 'A' && x <= 'Z') x = char(x - 'A' + 'a');
    if (y >= 'A' && y <= 'Z') y = char(y - 'A' + 'a');
    if (x != y) return false;
  }
  return true;
}

// Shows a token in a message: printable ASCII only, shortened, so binary
// garbage cannot break the one-line rule.
inline std::string printable(std::string_view s) {
  std::string out;
  const size_t n = s.size() < 24 ? s.size() : 24;
  for (size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (s.size() > n) out += "...";
  return out;
}

// printable() in single quotes. (Built by appending: GCC 12 warns falsely,
// -Wrestrict, on "'" + std::string.)
inline std::string quoted(std::string_view s) {
  std::string out(1, '\'');
  out += printable(s);
  out += '\'';
  return out;
}

// Whole-token parses: the token must be exactly one number.
inline bool parse_float(std::string_view t, float* out) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  const char* b = t.data();
  const char* e = b + t.size();
  auto r = std::from_chars(b, e, *out);
  if (r.ptr != e || t.empty()) return false;
  if (r.ec == std::errc::result_out_of_range) {
    // from_chars leaves the value alone on underflow and overflow; strtof
    // gives the rounded result (0, a subnormal or inf), which is what the
    // number means. Rare, so the copy does not matter.
    std::string copy(t);
    *out = std::strtof(copy.c_str(), nullptr);
  }
  return true;
}

inline bool parse_double(std::string_view t, double* out) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  const char* b = t.data();
  const char* e = b + t.size();
  auto r = std::from_chars(b, e, *out);
  if (r.ptr != e || t.empty()) return false;
  if (r.ec == std::errc::result_out_of_range) {
    std::string copy(t);
    *out = std::strtod(copy.c_str(), nullptr);
  }
  return true;
}

inline bool parse_int(std::string_view t, int64_t* out) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  const char* b = t.data();
  const char* e = b + t.size();
  auto r = std::from_chars(b, e, *out);
  return r.ec == std::errc() && r.ptr == e && !t.empty();
}

// Whitespace-separated tokens with line numbers.
class TokenScanner {
 public:
  explicit TokenScanner(BufferedReader* r, uint64_t first_line = 1) : r_(r), line_(first_line) {}

  // Next token; false at the end of input, or on a token that is too long
  // (too_long() tells which).
  bool next(std::string_view* tok) {
    for (;;) {
      const uint8_t* p = r_->data();
      const size_t n = r_->available();
      size_t i = 0;
      while (i < n && is_space(p[i])) {
        if (p[i] == '\n') ++line_;
        ++i;
      }
      r_->consume(i);
      if (i < n) break;
      if (!r_->fill(1)) return false;
    }
    size_t len = 0;
    for (;;) {
      const uint8_t* p = r_->data();
      const size_t n = r_->available();
      while (len < n && !is_space(p[len])) ++len;
      if (len < n) break;
      if (len >= kMaxTokenBytes) {
        too_long_ = true;
        return false;
      }
      if (!r_->fill(len + 1)) break;  // the last token runs to the end of the file
    }
    *tok = std::string_view(reinterpret_cast<const char*>(r_->data()), len);
    r_->consume(len);
    return true;
  }

  // Discards the rest of the current line (after a name or a comment).
  void skip_line() {
    for (;;) {
      const uint8_t* p = r_->data();
      const size_t n = r_->available();
      const void* nl = n ? std::memchr(p, '\n', n) : nullptr;
      if (nl) {
        r_->consume(size_t(static_cast<const uint8_t*>(nl) - p) + 1);
        ++line_;
        return;
      }
      r_->consume(n);
      if (!r_->fill(1)) return;
    }
  }

  uint64_t line() const { return line_; }
  bool too_long() const { return too_long_; }

 private:
  BufferedReader* r_;
  uint64_t line_;
  bool too_long_ = false;
};

// Whole lines (without '\n' and a trailing '\r'), with line numbers.
class LineScanner {
 public:
  explicit LineScanner(BufferedReader* r) : r_(r) {}

  bool next(std::string_view* line) {
    if (pending_) {
      r_->consume(pending_);
      pending_ = 0;
    }
    size_t scanned = 0;
    for (;;) {
      const uint8_t* p = r_->data();
      const size_t n = r_->available();
      const void* nl = n > scanned ? std::memchr(p + scanned, '\n', n - scanned) : nullptr;
      if (nl) {
        size_t len = size_t(static_cast<const uint8_t*>(nl) - p);
        pending_ = len + 1;
        if (len && p[len - 1] == '\r') --len;
        *line = std::string_view(reinterpret_cast<const char*>(p), len);
        ++line_;
        return true;
      }
      scanned = n;
      if (n >= kMaxLineBytes) {
        too_long_ = true;
        return false;
      }
      if (!r_->fill(n + 1)) {
        if (r_->available() == 0) return false;
        const uint8_t* q = r_->data();
        size_t len = r_->available();
        pending_ = len;
        if (q[len - 1] == '\r') --len;
        *line = std::string_view(reinterpret_cast<const char*>(q), len);
        ++line_;
        return true;
      }
    }
  }

  // Consumes the last line returned, so the reader continues right after it
  // (the binary body after a PLY header).
  void release() {
    r_->consume(pending_);
    pending_ = 0;
  }

  uint64_t line() const { return line_; }
  bool too_long() const { return too_long_; }

 private:
  BufferedReader* r_;
  size_t pending_ = 0;
  uint64_t line_ = 0;
  bool too_long_ = false;
};

// Splits a line into whitespace-separated fields.
class FieldSplitter {
 public:
  explicit FieldSplitter(std::string_view s) : s_(s) {}
  bool next(std::string_view* f) {
    while (i_ < s_.size() && is_space(uint8_t(s_[i_]))) ++i_;
    if (i_ >= s_.size()) return false;
    const size_t b = i_;
    while (i_ < s_.size() && !is_space(uint8_t(s_[i_]))) ++i_;
    *f = s_.substr(b, i_ - b);
    return true;
  }
  std::string_view rest() const { return s_.substr(i_); }

 private:
  std::string_view s_;
  size_t i_ = 0;
};

}  // namespace qc::io

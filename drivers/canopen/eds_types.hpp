#pragma once
// The EDS module's own helpers (not a public header): CiA 301 data types and how their values
// compare and print, shared by the parser (eds.cpp) and the checks against it (eds_check.cpp).
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>

#include "hex.hpp"
#include "tau/canopen/eds.hpp"

namespace tau::canopen::eds_detail {

using detail::hex;

enum class Kind : std::uint8_t { kBool, kSigned, kUnsigned, kReal, kText, kOther };

struct TypeInfo {
  const char* name;
  unsigned size;  ///< bytes; 0 = variable length
  std::uint16_t code;
  Kind kind;
};

// CiA 301 table 44 (0x000E and 0x0017 are reserved).
inline constexpr TypeInfo kTypes[] = {
    {"BOOLEAN", 1, 0x0001, Kind::kBool},          {"INTEGER8", 1, 0x0002, Kind::kSigned},
    {"INTEGER16", 2, 0x0003, Kind::kSigned},      {"INTEGER32", 4, 0x0004, Kind::kSigned},
    {"UNSIGNED8", 1, 0x0005, Kind::kUnsigned},    {"UNSIGNED16", 2, 0x0006, Kind::kUnsigned},
    {"UNSIGNED32", 4, 0x0007, Kind::kUnsigned},   {"REAL32", 4, 0x0008, Kind::kReal},
    {"VISIBLE_STRING", 0, 0x0009, Kind::kText},   {"OCTET_STRING", 0, 0x000A, Kind::kText},
    {"UNICODE_STRING", 0, 0x000B, Kind::kText},   {"TIME_OF_DAY", 6, 0x000C, Kind::kOther},
    {"TIME_DIFFERENCE", 6, 0x000D, Kind::kOther}, {"DOMAIN", 0, 0x000F, Kind::kText},
    {"INTEGER24", 3, 0x0010, Kind::kSigned},      {"REAL64", 8, 0x0011, Kind::kReal},
    {"INTEGER40", 5, 0x0012, Kind::kSigned},      {"INTEGER48", 6, 0x0013, Kind::kSigned},
    {"INTEGER56", 7, 0x0014, Kind::kSigned},      {"INTEGER64", 8, 0x0015, Kind::kSigned},
    {"UNSIGNED24", 3, 0x0016, Kind::kUnsigned},   {"UNSIGNED40", 5, 0x0018, Kind::kUnsigned},
    {"UNSIGNED48", 6, 0x0019, Kind::kUnsigned},   {"UNSIGNED56", 7, 0x001A, Kind::kUnsigned},
    {"UNSIGNED64", 8, 0x001B, Kind::kUnsigned},
};

inline const TypeInfo* type_info(std::uint16_t code) noexcept {
  for (const TypeInfo& t : kTypes) {
    if (t.code == code) return &t;
  }
  return nullptr;
}

inline std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

inline std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

inline std::optional<std::uint32_t> parse_hex(std::string_view s) noexcept {
  if (s.empty() || s.size() > 8) return std::nullopt;
  std::uint32_t v = 0;
  for (char c : s) {
    int d = 0;
    if (c >= '0' && c <= '9') {
      d = c - '0';
    } else if (c >= 'A' && c <= 'F') {
      d = c - 'A' + 10;
    } else if (c >= 'a' && c <= 'f') {
      d = c - 'a' + 10;
    } else {
      return std::nullopt;
    }
    v = v * 16U + static_cast<std::uint32_t>(d);
  }
  return v;
}

/// An integer as CiA 306 writes it: decimal, 0x hex or 0-prefixed octal, with an optional sign.
struct Integer {
  bool negative = false;
  bool decimal = true;
  std::uint64_t magnitude = 0;
};

inline std::optional<Integer> parse_integer(std::string_view s) noexcept {
  Integer n;
  if (!s.empty() && (s.front() == '-' || s.front() == '+')) {
    n.negative = s.front() == '-';
    s.remove_prefix(1);
  }
  unsigned base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    base = 16;
    s.remove_prefix(2);
  } else if (s.size() > 1 && s[0] == '0') {
    base = 8;
    s.remove_prefix(1);
  }
  if (s.empty()) return std::nullopt;
  n.decimal = base == 10;
  for (char c : s) {
    unsigned d = 0;
    if (c >= '0' && c <= '9') {
      d = static_cast<unsigned>(c - '0');
    } else if (c >= 'a' && c <= 'f') {
      d = static_cast<unsigned>(c - 'a' + 10);
    } else if (c >= 'A' && c <= 'F') {
      d = static_cast<unsigned>(c - 'A' + 10);
    } else {
      return std::nullopt;
    }
    if (d >= base) return std::nullopt;
    if (n.magnitude > (UINT64_MAX - d) / base) return std::nullopt;  // overflow
    n.magnitude = n.magnitude * base + d;
  }
  return n;
}

inline std::uint64_t width_mask(unsigned bytes) noexcept {
  return bytes >= 8 ? UINT64_MAX : (std::uint64_t{1} << (8U * bytes)) - 1U;
}

/// `bits` of a `bytes`-wide value as a signed number (sign-extended).
inline std::int64_t as_signed(std::uint64_t bits, unsigned bytes) noexcept {
  if (bytes >= 8) return static_cast<std::int64_t>(bits);
  const std::uint64_t sign = std::uint64_t{1} << (8U * bytes - 1U);
  return static_cast<std::int64_t>((bits ^ sign) - sign);
}

/// a < b for two values of type `t`.
inline bool less(const TypeInfo& t, std::uint64_t a, std::uint64_t b) noexcept {
  switch (t.kind) {
    case Kind::kSigned:
      return as_signed(a, t.size) < as_signed(b, t.size);
    case Kind::kReal:
      if (t.size == 4) {
        float fa = 0;
        float fb = 0;
        const auto ua = static_cast<std::uint32_t>(a);
        const auto ub = static_cast<std::uint32_t>(b);
        std::memcpy(&fa, &ua, sizeof fa);
        std::memcpy(&fb, &ub, sizeof fb);
        return fa < fb;
      } else {
        double da = 0;
        double db = 0;
        std::memcpy(&da, &a, sizeof da);
        std::memcpy(&db, &b, sizeof db);
        return da < db;
      }
    default:
      return a < b;
  }
}

inline bool numeric(const TypeInfo& t) noexcept {
  return t.kind == Kind::kBool || t.kind == Kind::kSigned || t.kind == Kind::kUnsigned ||
         t.kind == Kind::kReal;
}

inline std::string type_text(const TypeInfo& t) {
  if (t.size == 0) return std::string(t.name) + " (variable length)";
  return std::string(t.name) + " (" + std::to_string(t.size) + (t.size == 1 ? " byte)" : " bytes)");
}

inline std::string entry_name(std::uint16_t index, std::uint8_t sub) {
  return hex(index, 4) + ":" + std::to_string(sub);
}

/// The value `bits` of a `bytes`-wide object of type `t` as text: "8", "-1", "0x80000181".
inline std::string value_text(std::uint16_t type, std::uint64_t bits, unsigned bytes) {
  const TypeInfo* t = type_info(type);
  if (t != nullptr && t->kind == Kind::kSigned) return std::to_string(as_signed(bits, bytes));
  if (bits > 0xFFFF) return hex(static_cast<std::uint32_t>(bits), 8);
  return std::to_string(bits);
}

}  // namespace tau::canopen::eds_detail

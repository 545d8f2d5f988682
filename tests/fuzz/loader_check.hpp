#pragma once
// What every loader fuzz target checks of an error: it names the source it was given first
// ("SOURCE:LINE: reason", "SOURCE: reason" or, where a loader does, "SOURCE:OFFSET: reason"),
// so an operator finds the place; an error of any other type is a crash of the loader.
#include <cstring>
#include <string_view>

#include "fuzz_input.hpp"

namespace tau::fuzz {

/// `what` starts with `source` followed by ':' (and, when `need_line`, digits and ": ").
inline bool names_source(const char* what, std::string_view source, bool need_line) noexcept {
  const std::string_view w(what);
  if (w.substr(0, source.size()) != source || w.size() <= source.size() ||
      w[source.size()] != ':') {
    return false;
  }
  if (!need_line) return true;
  std::size_t i = source.size() + 1;
  const std::size_t digits = i;
  while (i < w.size() && w[i] >= '0' && w[i] <= '9') ++i;
  return i > digits && w.substr(i, 2) == ": ";
}

}  // namespace tau::fuzz

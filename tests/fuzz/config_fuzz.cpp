// Fuzz target: the controller's configuration loader (tau::service::parse_config). Any text
// gives either ConfigError "SOURCE[:LINE]: reason" or a configuration; then that configuration
// passes validate(), and print_config() of it parses back to a configuration that prints the
// same (the documented round trip): nothing read was silently dropped or changed.
// And every value the file gave in a section's own keys is the value printed: a number that
// does not fit its field is refused, not wrapped or rounded into it.
// The source name points into a directory that does not exist, so a relative [drives.N] dcf
// path names no file.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "fuzz_input.hpp"
#include "loader_check.hpp"
#include "tau/service/config.hpp"
#include "toml++/toml.h"

namespace {

constexpr std::string_view kSource = "/nonexistent-tau-fuzz/controller.toml";

/// The same value, a number compared as a number (500 and 500.0 are the same rate), a scalar
/// given for every drive the same as each element printed.
bool same_value(const toml::node& given, const toml::node& printed) {
  if (const toml::array* pa = printed.as_array(); pa != nullptr && !given.is_array()) {
    for (const toml::node& e : *pa) {
      if (!same_value(given, e)) return false;
    }
    return true;
  }
  if (given.is_array() && printed.is_array()) {
    const toml::array& ga = *given.as_array();
    const toml::array& pa = *printed.as_array();
    if (ga.size() != pa.size()) return false;
    for (std::size_t i = 0; i < ga.size(); ++i) {
      if (!same_value(ga[i], pa[i])) return false;
    }
    return true;
  }
  if (given.is_number() && printed.is_number()) {
    if (given.is_integer() && printed.is_integer()) {
      return given.value<std::int64_t>() == printed.value<std::int64_t>();
    }
    return given.value<double>() == printed.value<double>();
  }
  if (given.is_string() && printed.is_string()) {
    return given.value<std::string>() == printed.value<std::string>();
  }
  if (given.is_boolean() && printed.is_boolean()) {
    return given.value<bool>() == printed.value<bool>();
  }
  return false;
}

/// Every key of the sections' own (not [drives.N]) of the given text, against the printed text.
void check_values_kept(std::string_view text, const std::string& printed) {
  const toml::table given = toml::parse(text, std::string(kSource));
  const toml::table out = toml::parse(std::string_view(printed), std::string("printed"));
  for (const auto& [section, node] : given) {
    const toml::table* gt = node.as_table();
    const toml::table* pt = out[section.str()].as_table();
    if (gt == nullptr || pt == nullptr) continue;  // parse_config() refused a stray key already
    for (const auto& [key, value] : *gt) {
      if (value.is_table()) continue;  // [drives.N]: mapping strings are printed normalised
      const toml::node* p = pt->get(key.str());
      if (p == nullptr || !same_value(value, *p)) {
        std::fprintf(stderr, "[%s] %s: given and printed differ\n--- printed:\n%s\n",
                     std::string(section.str()).c_str(), std::string(key.str()).c_str(),
                     printed.c_str());
        TAU_FUZZ_CHECK(false, "a value given in the file is the value that takes effect");
      }
    }
  }
}

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  tau::service::ServiceConfig c;
  try {
    c = tau::service::parse_config(text, std::string(kSource));
  } catch (const tau::service::ConfigError& e) {
    TAU_FUZZ_CHECK(tau::fuzz::names_source(e.what(), kSource, false),
                   "ConfigError names the source");
    return 0;
  }
  try {
    tau::service::validate(c);
  } catch (const tau::service::ConfigError& e) {
    std::fprintf(stderr, "validate: %s\n", e.what());
    TAU_FUZZ_CHECK(false, "a loaded configuration passes validate()");
  }
  const std::string printed = tau::service::print_config(c);
  check_values_kept(text, printed);
  std::string reprinted;
  try {
    reprinted = tau::service::print_config(tau::service::parse_config(printed, "round trip"));
  } catch (const tau::service::ConfigError& e) {
    std::fprintf(stderr, "round trip: %s\n--- printed:\n%s\n", e.what(), printed.c_str());
    TAU_FUZZ_CHECK(false, "print_config() of a loaded configuration loads again");
  }
  if (reprinted != printed) {
    std::fprintf(stderr, "--- printed:\n%s\n--- reprinted:\n%s\n", printed.c_str(),
                 reprinted.c_str());
    TAU_FUZZ_CHECK(false, "print_config() round trip gives the same configuration");
  }
  return 0;
}

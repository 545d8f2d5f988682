// Fuzz target: the controller's configuration loader (tau::service::parse_config). Any text
// gives either ConfigError "SOURCE[:LINE]: reason" or a configuration; then that configuration
// passes validate(), and print_config() of it parses back to a configuration that prints the
// same (the documented round trip): nothing read was silently dropped or changed.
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

namespace {
constexpr std::string_view kSource = "/nonexistent-tau-fuzz/controller.toml";
}  // namespace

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

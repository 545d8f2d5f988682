#pragma once
// The per-drive tables of the controller's file, [drives.1] .. [drives.3] (arm numbers):
//
//   [drives.1]
//   dcf = "drive1.dcf"             # the drive's EDS or DCF (relative to the file): what the
//                                  # master writes is checked against it, and a DCF's
//                                  # ParameterValues are written at start-up, in file order
//   rpdo1 = ["0x6040", "0x607A"]   # PDO mappings, objects in order (sub 0; sizes known)
//   tpdo1 = ["0x6041", "0x6064", "0x6077"]
//   tpdo2 = ["0x606C", "0x60F4"]
//   [drives.1.sdo]                 # the drive's own parameters, written in this order after
//   0x6081 = 100000                # the DCF's; size from the DCF, else from the CiA 402
//   "0x608F:1" = 4096              # object, else { value = .., bytes = 1..4 }
//   0x2001 = { value = 3, bytes = 2 }
//
// Internal to tau_service (config.cpp). Throws ConfigError "file:line: reason".
#include <toml++/toml.h>

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "tau/canopen/config.hpp"
#include "tau/canopen/eds.hpp"
#include "tau/service/config.hpp"

namespace tau::service::detail {

/// What read_drive_tables() took: the keys of [drives] ("1", "2", "3"), so they are not
/// unknown keys, and the drives' files, applied once the master's settings are complete.
struct DriveTables {
  std::vector<std::string> keys;
  std::array<std::optional<canopen::ObjectDictionaryFile>, 3> files;
  std::array<std::size_t, 3> own_parameters{};  ///< [drives.N.sdo] entries (after the DCF's)
};
/// Reads the tables into `config` (mappings, [drives.N.sdo], the files' paths and contents).
DriveTables read_drive_tables(const toml::table& root, const std::string& source,
                              ServiceConfig& config);
/// After the rates are applied: each file's ParameterValues go first into the drive's
/// parameters, then every object the master writes is checked against the file (exists,
/// writable, its size, within limits). Throws ConfigError with the file's messages.
void apply_drive_files(const DriveTables& tables, ServiceConfig& config);
/// The tables as TOML (only what differs from the defaults); print_config() appends them.
[[nodiscard]] std::string print_drive_tables(const ServiceConfig& config);

}  // namespace tau::service::detail

#pragma once
// A drive's EDS or a cell's DCF (CiA 306, INI format), read off the RT path: to check that every
// object the master reads and writes at start-up exists with that size and access, and to take
// the DCF's own parameter writes (ParameterValue) into the start-up sequence, in file order.
// Nothing here throws: the loaders return the file and a list of "file:line: reason" messages.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tau/canopen/configurator.hpp"

namespace tau::canopen {

/// CiA 306 AccessType.
enum class Access : std::uint8_t { kRo, kWo, kRw, kRwr, kRww, kConst };
[[nodiscard]] bool writable(Access a) noexcept;  ///< wo, rw, rwr, rww
[[nodiscard]] bool readable(Access a) noexcept;  ///< everything but wo

/// Data type codes (CiA 301 table 44), as in the files' DataType.
namespace dt {
inline constexpr std::uint16_t kBoolean = 0x0001;
inline constexpr std::uint16_t kInteger8 = 0x0002;
inline constexpr std::uint16_t kInteger16 = 0x0003;
inline constexpr std::uint16_t kInteger32 = 0x0004;
inline constexpr std::uint16_t kUnsigned8 = 0x0005;
inline constexpr std::uint16_t kUnsigned16 = 0x0006;
inline constexpr std::uint16_t kUnsigned32 = 0x0007;
inline constexpr std::uint16_t kReal32 = 0x0008;
inline constexpr std::uint16_t kVisibleString = 0x0009;
inline constexpr std::uint16_t kOctetString = 0x000A;
inline constexpr std::uint16_t kDomain = 0x000F;
inline constexpr std::uint16_t kInteger64 = 0x0015;
inline constexpr std::uint16_t kUnsigned64 = 0x001B;
}  // namespace dt
/// "UNSIGNED16", or "" for a code this module does not know.
[[nodiscard]] const char* data_type_name(std::uint16_t type) noexcept;
/// Size [bytes] of a value of `type`; 0 for the variable-length ones (strings, DOMAIN).
[[nodiscard]] unsigned data_type_size(std::uint16_t type) noexcept;

/// A value as written in the file and, for the numeric types, as the SDO carries it.
struct OdValue {
  std::string text;  ///< as in the file, e.g. "$NODEID+0x180"
  std::uint64_t bits =
      0;         ///< numeric: the type's bytes (two's complement, IEEE 754), $NODEID added
  int line = 0;  ///< the line of the key
};

/// One value of the dictionary: a VAR object (sub-index 0) or one sub-index of an ARRAY/RECORD.
struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t object_type = 0x7;  ///< of the object: 0x7 VAR, 0x8 ARRAY, 0x9 RECORD
  std::string name;                ///< ParameterName (of the sub-index where it has one)
  std::uint16_t data_type = 0;
  Access access = Access::kRo;
  bool pdo_mapping = false;
  bool has_default = false, has_low = false, has_high = false, has_parameter = false;
  OdValue default_value, low_limit, high_limit;
  OdValue parameter_value;  ///< DCF: the value this node is to have
  int line = 0;             ///< the line of its section header
};

struct ObjectDictionaryFile {
  std::string source;                   ///< the file name in messages
  std::uint8_t node_id = 0;             ///< the node-ID $NODEID was evaluated with
  bool dcf = false;                     ///< has [DeviceComissioning]
  std::uint8_t dcf_node_id = 0;         ///< [DeviceComissioning] NodeID; 0 = not given
  std::uint32_t dcf_baudrate_kbit = 0;  ///< [DeviceComissioning] Baudrate [kbit/s]; 0 = not given
  std::vector<OdEntry> entries;         ///< in file order (of their sections)
  /// The entry index:sub, or nullptr.
  [[nodiscard]] const OdEntry* find(std::uint16_t index, std::uint8_t subindex) const noexcept;
  /// Whether the file defines object `index` at all (any sub-index).
  [[nodiscard]] bool has_object(std::uint16_t index) const noexcept;
};

struct OdLoad {
  ObjectDictionaryFile file;
  std::vector<std::string> errors;  ///< "drive.eds:14: [6060] unknown DataType 0x0099"
  [[nodiscard]] bool ok() const noexcept { return errors.empty(); }
};

/// Parses EDS/DCF `text`; `source` names it in the messages. $NODEID is evaluated with
/// `node_id` (1..127), or with the DCF's NodeID when `node_id` is 0; a DCF for another node is
/// an error.
[[nodiscard]] OdLoad parse_object_dictionary(std::string_view text, std::string_view source,
                                             std::uint8_t node_id);
/// Reads and parses the file at `path`.
[[nodiscard]] OdLoad load_object_dictionary(const std::string& path, std::uint8_t node_id);

/// The master's `steps` (build_steps()) against the file: each write exists, is writable, has
/// the step's size and lies within LowLimit..HighLimit; each read exists, is readable and has
/// the step's size. One message per violation, naming node, object and what is wrong.
[[nodiscard]] std::vector<std::string> validate_writes(const ObjectDictionaryFile& file,
                                                       const SdoSteps& steps);

struct ParameterWrites {
  std::vector<SdoStep> steps;          ///< expedited writes, in file order
  std::vector<std::string> conflicts;  ///< values the master owns, not taken (see below)
  std::vector<std::string> errors;     ///< values that cannot be written (longer than 4 bytes)
  [[nodiscard]] bool ok() const noexcept { return conflicts.empty() && errors.empty(); }
};

/// The DCF's ParameterValues of writable objects as SDO writes, in file order. Not taken: what
/// `master_steps` writes and the PDO objects 0x1400-0x1BFF (the master owns them; reported as
/// a conflict when the DCF's value differs from the master's, or for a PDO object the master
/// leaves alone, from its DefaultValue), 0x1010/0x1011 (store/restore: commands) and the
/// master's process data 0x6040/0x607A (conflicts). Read-only values are skipped.
[[nodiscard]] ParameterWrites parameter_writes(const ObjectDictionaryFile& file,
                                               const SdoSteps& master_steps);

}  // namespace tau::canopen

#pragma once
// The fake drive's object dictionary: a fixed table of (index, subindex) entries of at most
// 4 bytes (everything the SDO server serves expedited). Values are stored as their raw
// little-endian bit pattern in a uint32_t; signed objects are sign-extended on read.
// It also describes itself for the EDS (eds_writer.hpp, generated at build time): each entry's
// name, the name and kind of each ARRAY/RECORD object, and the visible-string objects the drive
// serves outside the table.
#include <array>
#include <cstddef>
#include <cstdint>

namespace tau::fake {

enum class Access : std::uint8_t { kReadOnly, kReadWrite };

/// CiA 301 data type codes (the EDS DataType field) of the entries the dictionary holds.
enum class DataType : std::uint16_t {
  kInteger8 = 0x0002,
  kInteger16 = 0x0003,
  kInteger32 = 0x0004,
  kUnsigned8 = 0x0005,
  kUnsigned16 = 0x0006,
  kUnsigned32 = 0x0007,
  kVisibleString = 0x0009,
};

/// CiA 301 object code of an object (the EDS ObjectType).
enum class ObjectKind : std::uint8_t { kVar = 0x7, kArray = 0x8, kRecord = 0x9 };

/// Flags of ObjectDictionary::add().
enum OdFlag : std::uint8_t {
  kPdoMappable = 1U << 0,   ///< OdEntry::pdo_mappable
  kNodeRelative = 1U << 1,  ///< the default is node-ID + a constant (EDS "$NODEID+0x180")
};

/// What the EDS says of an entry beyond its value (kept beside the table, off the hot path).
struct OdEntryInfo {
  const char* name = "";  ///< ParameterName (a string literal)
  bool node_relative = false;
};

/// An ARRAY or RECORD object: the name of the object as a whole (its entries have their own).
struct OdObjectInfo {
  std::uint16_t index = 0;
  const char* name = "";  ///< a string literal
  ObjectKind kind = ObjectKind::kRecord;
};

/// A VISIBLE_STRING object at sub-index 0, served by the drive itself (not in the table).
struct OdStringInfo {
  std::uint16_t index = 0;
  const char* name = "";  ///< a string literal
  Access access = Access::kReadOnly;
};

struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size_bytes = 0;  ///< 1, 2 or 4
  bool is_signed = false;
  Access access = Access::kReadOnly;
  std::uint32_t value = 0;          ///< raw bit pattern, only the low size_bytes are used
  std::uint32_t default_value = 0;  ///< restored by reset node / reset communication
  /// May be mapped into a PDO (a TPDO if readable, an RPDO only if also writable).
  bool pdo_mappable = false;
};

/// The CiA 301 data type of an entry (from its size and signedness).
[[nodiscard]] constexpr DataType data_type(const OdEntry& e) noexcept {
  switch (e.size_bytes) {
    case 1:
      return e.is_signed ? DataType::kInteger8 : DataType::kUnsigned8;
    case 2:
      return e.is_signed ? DataType::kInteger16 : DataType::kUnsigned16;
    default:
      return e.is_signed ? DataType::kInteger32 : DataType::kUnsigned32;
  }
}

class ObjectDictionary {
 public:
  static constexpr std::size_t kCapacity = 160;
  static constexpr std::size_t kNoSlot = kCapacity;
  static constexpr std::size_t kObjectCapacity = 32;
  static constexpr std::size_t kStringCapacity = 8;

  /// Adds an entry of a numeric `type` (configuration time), `flags` from OdFlag. An entry
  /// other than sub-index 0 belongs to an object declared with add_object() first. Throws
  /// std::logic_error on a duplicate, an overflow or an undeclared object.
  void add(std::uint16_t index, std::uint8_t subindex, DataType type, Access access,
           std::uint32_t default_value, const char* name, std::uint8_t flags = 0);
  /// Declares the ARRAY or RECORD object `index` (configuration time). Throws std::logic_error
  /// on a duplicate, an overflow or an object whose entries were added already.
  void add_object(std::uint16_t index, const char* name, ObjectKind kind);
  /// Declares a visible-string object the drive serves itself (configuration time).
  void add_string(std::uint16_t index, const char* name, Access access);

  [[nodiscard]] OdEntry* find(std::uint16_t index, std::uint8_t subindex) noexcept;
  [[nodiscard]] const OdEntry* find(std::uint16_t index, std::uint8_t subindex) const noexcept;
  [[nodiscard]] bool has_index(std::uint16_t index) const noexcept;
  /// Position of an entry in the table (stable after configuration), kNoSlot when absent.
  [[nodiscard]] std::size_t slot(std::uint16_t index, std::uint8_t subindex) const noexcept;

  /// Raw value (0 when absent: a programming error, the drive only reads its own objects).
  [[nodiscard]] std::uint32_t u32(std::uint16_t index, std::uint8_t subindex) const noexcept;
  /// Sign-extended value for signed entries.
  [[nodiscard]] std::int32_t i32(std::uint16_t index, std::uint8_t subindex) const noexcept;
  /// Sets the raw value, masked to the entry size. No access check (the drive's own updates).
  void set(std::uint16_t index, std::uint8_t subindex, std::uint32_t raw) noexcept;

  /// Restores defaults of the communication area 0x1000..0x1FFF (NMT reset communication).
  void reset_communication() noexcept;
  /// Restores every default (NMT reset node).
  void reset_all() noexcept;

  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  [[nodiscard]] const OdEntry& at(std::size_t i) const noexcept { return entries_[i]; }
  [[nodiscard]] OdEntry& at(std::size_t i) noexcept { return entries_[i]; }
  [[nodiscard]] const OdEntryInfo& info(std::size_t i) const noexcept { return info_[i]; }

  /// The ARRAY/RECORD declaration of `index`, or nullptr for a VAR (or no such object).
  [[nodiscard]] const OdObjectInfo* object(std::uint16_t index) const noexcept;
  [[nodiscard]] std::size_t string_count() const noexcept { return string_count_; }
  [[nodiscard]] const OdStringInfo& string_at(std::size_t i) const noexcept { return strings_[i]; }

 private:
  std::array<OdEntry, kCapacity> entries_{};
  std::size_t count_ = 0;
  std::array<OdEntryInfo, kCapacity> info_{};
  std::array<OdObjectInfo, kObjectCapacity> objects_{};
  std::size_t object_count_ = 0;
  std::array<OdStringInfo, kStringCapacity> strings_{};
  std::size_t string_count_ = 0;
};

/// Masks a raw value to `size_bytes`.
[[nodiscard]] constexpr std::uint32_t mask_to_size(std::uint32_t raw,
                                                   std::uint8_t size_bytes) noexcept {
  return size_bytes >= 4 ? raw : raw & ((1U << (8U * size_bytes)) - 1U);
}

}  // namespace tau::fake

#include "tau/fake/object_dictionary.hpp"

#include <cstdio>
#include <stdexcept>
#include <string>
#include <utility>

namespace tau::fake {

namespace {

std::string entry_name(std::uint16_t index, std::uint8_t subindex) {
  char name[24];
  std::snprintf(name, sizeof name, "0x%04X sub %u", index, subindex);
  return name;
}

/// Size [bytes] and signedness of a numeric type; size 0 for the others.
std::pair<std::uint8_t, bool> layout(DataType type) noexcept {
  switch (type) {
    case DataType::kInteger8:
      return {1, true};
    case DataType::kInteger16:
      return {2, true};
    case DataType::kInteger32:
      return {4, true};
    case DataType::kUnsigned8:
      return {1, false};
    case DataType::kUnsigned16:
      return {2, false};
    case DataType::kUnsigned32:
      return {4, false};
    default:
      return {0, false};
  }
}

}  // namespace

void ObjectDictionary::add(std::uint16_t index, std::uint8_t subindex, DataType type, Access access,
                           std::uint32_t default_value, const char* name, std::uint8_t flags) {
  const std::string what = entry_name(index, subindex);
  if (find(index, subindex) != nullptr) {
    throw std::logic_error("object dictionary: duplicate entry " + what);
  }
  if (count_ == kCapacity) {
    throw std::logic_error("object dictionary full at " + what + ": raise kCapacity");
  }
  const auto [size_bytes, is_signed] = layout(type);
  if (size_bytes == 0) {
    throw std::logic_error("object dictionary: entry " + what +
                           " must be a 1, 2 or 4 byte integer");
  }
  if (subindex != 0 && object(index) == nullptr) {
    throw std::logic_error("object dictionary: entry " + what +
                           " of an object not declared with add_object()");
  }
  const std::uint32_t v = mask_to_size(default_value, size_bytes);
  const bool pdo_mappable = (flags & kPdoMappable) != 0;
  info_[count_] = OdEntryInfo{name, (flags & kNodeRelative) != 0};
  entries_[count_++] = OdEntry{index, subindex, size_bytes, is_signed, access, v, v, pdo_mappable};
}

void ObjectDictionary::add_object(std::uint16_t index, const char* name, ObjectKind kind) {
  const std::string what = entry_name(index, 0);
  if (object(index) != nullptr || has_index(index)) {
    throw std::logic_error("object dictionary: object " + what + " declared twice or too late");
  }
  if (object_count_ == kObjectCapacity) {
    throw std::logic_error("object dictionary: objects full at " + what +
                           ": raise kObjectCapacity");
  }
  if (kind == ObjectKind::kVar) {
    throw std::logic_error("object dictionary: " + what + ": a VAR needs no declaration");
  }
  objects_[object_count_++] = OdObjectInfo{index, name, kind};
}

void ObjectDictionary::add_string(std::uint16_t index, const char* name, Access access) {
  for (std::size_t i = 0; i < string_count_; ++i) {
    if (strings_[i].index == index) {
      throw std::logic_error("object dictionary: string " + entry_name(index, 0) +
                             " declared twice");
    }
  }
  if (string_count_ == kStringCapacity) {
    throw std::logic_error("object dictionary: strings full at " + entry_name(index, 0) +
                           ": raise kStringCapacity");
  }
  strings_[string_count_++] = OdStringInfo{index, name, access};
}

const OdObjectInfo* ObjectDictionary::object(std::uint16_t index) const noexcept {
  for (std::size_t i = 0; i < object_count_; ++i) {
    if (objects_[i].index == index) return &objects_[i];
  }
  return nullptr;
}

OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t subindex) noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].index == index && entries_[i].subindex == subindex) return &entries_[i];
  }
  return nullptr;
}

const OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t subindex) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].index == index && entries_[i].subindex == subindex) return &entries_[i];
  }
  return nullptr;
}

bool ObjectDictionary::has_index(std::uint16_t index) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].index == index) return true;
  }
  return false;
}

std::size_t ObjectDictionary::slot(std::uint16_t index, std::uint8_t subindex) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].index == index && entries_[i].subindex == subindex) return i;
  }
  return kNoSlot;
}

std::uint32_t ObjectDictionary::u32(std::uint16_t index, std::uint8_t subindex) const noexcept {
  const OdEntry* e = find(index, subindex);
  return e != nullptr ? e->value : 0U;
}

std::int32_t ObjectDictionary::i32(std::uint16_t index, std::uint8_t subindex) const noexcept {
  const OdEntry* e = find(index, subindex);
  if (e == nullptr) return 0;
  std::uint32_t v = e->value;
  if (e->is_signed && e->size_bytes < 4) {
    const std::uint32_t sign = 1U << (8U * e->size_bytes - 1U);
    if ((v & sign) != 0U) v |= ~((sign << 1U) - 1U);
  }
  return static_cast<std::int32_t>(v);
}

void ObjectDictionary::set(std::uint16_t index, std::uint8_t subindex, std::uint32_t raw) noexcept {
  OdEntry* e = find(index, subindex);
  if (e != nullptr) e->value = mask_to_size(raw, e->size_bytes);
}

void ObjectDictionary::reset_communication() noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].index >= 0x1000 && entries_[i].index <= 0x1FFF) {
      entries_[i].value = entries_[i].default_value;
    }
  }
}

void ObjectDictionary::reset_all() noexcept {
  for (std::size_t i = 0; i < count_; ++i) entries_[i].value = entries_[i].default_value;
}

}  // namespace tau::fake

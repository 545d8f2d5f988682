#include "tau/fake/object_dictionary.hpp"

#include <cstdio>
#include <stdexcept>
#include <string>

namespace tau::fake {

void ObjectDictionary::add(std::uint16_t index, std::uint8_t subindex, std::uint8_t size_bytes,
                           bool is_signed, Access access, std::uint32_t default_value,
                           bool pdo_mappable) {
  char name[24];
  std::snprintf(name, sizeof name, "0x%04X sub %u", index, subindex);
  if (find(index, subindex) != nullptr) {
    throw std::logic_error(std::string("object dictionary: duplicate entry ") + name);
  }
  if (count_ == kCapacity) {
    throw std::logic_error(std::string("object dictionary full at ") + name + ": raise kCapacity");
  }
  if (size_bytes != 1 && size_bytes != 2 && size_bytes != 4) {
    throw std::logic_error(std::string("object dictionary: entry ") + name +
                           " must be 1, 2 or 4 bytes");
  }
  const std::uint32_t v = mask_to_size(default_value, size_bytes);
  entries_[count_++] = OdEntry{index, subindex, size_bytes, is_signed, access, v, v, pdo_mappable};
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

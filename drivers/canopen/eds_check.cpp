// The checks of a configuration against a drive's object dictionary (EDS/DCF): the master's and
// the DCF's writes against each object's access, type and limits (eds.cpp parses the file).
#include <string>
#include <vector>

#include "eds_types.hpp"
#include "tau/canopen/eds.hpp"

namespace tau::canopen {

using namespace eds_detail;  // the data types (eds_types.hpp)

std::vector<std::string> validate_writes(const ObjectDictionaryFile& file, const SdoSteps& steps) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < steps.count && i < steps.steps.size(); ++i) {
    const SdoStep& s = steps.steps[i];
    std::string what = "node " + std::to_string(file.node_id) + ": " +
                       (s.read ? "read " : "write ") + entry_name(s.index, s.subindex);
    if (!s.read) what += " = " + std::to_string(s.value);
    const OdEntry* e = file.find(s.index, s.subindex);
    if (e == nullptr) {
      out.push_back(what + ": " +
                    (file.has_object(s.index) ? "object " + hex(s.index, 4) + " has no sub-index " +
                                                    std::to_string(s.subindex)
                                              : "no object " + hex(s.index, 4)) +
                    " in " + file.source);
      continue;
    }
    const std::string at = file.source + ":" + std::to_string(e->line);
    if (!e->name.empty()) what += " (" + e->name + ")";
    const char* access = "";
    switch (e->access) {
      case Access::kRo:
        access = "ro";
        break;
      case Access::kWo:
        access = "wo";
        break;
      case Access::kConst:
        access = "const";
        break;
      default:
        break;
    }
    if (s.read ? !readable(e->access) : !writable(e->access)) {
      out.push_back(what + ": " + at + " declares it " + access + ", not " +
                    (s.read ? "readable" : "writable"));
    }
    const TypeInfo* t = type_info(e->data_type);
    if (t == nullptr || t->size != s.size) {
      out.push_back(what + ": " + std::to_string(s.size) + (s.size == 1 ? " byte" : " bytes") +
                    ", but " + at + " declares " +
                    (t != nullptr ? type_text(*t) : hex(e->data_type, 4)));
      continue;
    }
    if (s.read || !numeric(*t) || t->size > 4) continue;
    const std::uint64_t v = s.value & width_mask(t->size);
    if (e->has_low && less(*t, v, e->low_limit.bits)) {
      out.push_back(what + ": below LowLimit " + e->low_limit.text + " (" + at + ")");
    }
    if (e->has_high && less(*t, e->high_limit.bits, v)) {
      out.push_back(what + ": above HighLimit " + e->high_limit.text + " (" + at + ")");
    }
  }
  return out;
}

ParameterWrites parameter_writes(const ObjectDictionaryFile& file, const SdoSteps& master_steps) {
  ParameterWrites out;
  std::vector<const OdEntry*> order;
  for (const OdEntry& e : file.entries) {
    if (e.has_parameter) order.push_back(&e);
  }
  std::stable_sort(order.begin(), order.end(), [](const OdEntry* a, const OdEntry* b) {
    return a->parameter_value.line < b->parameter_value.line;
  });
  for (const OdEntry* e : order) {
    if (!writable(e->access)) continue;  // a DCF records read-only values too
    const TypeInfo* t = type_info(e->data_type);
    const unsigned size = t != nullptr ? t->size : 0;
    const std::string what = file.source + ":" + std::to_string(e->parameter_value.line) +
                             ": node " + std::to_string(file.node_id) + " " +
                             entry_name(e->index, e->subindex) +
                             (e->name.empty() ? "" : " (" + e->name + ")") + " ParameterValue " +
                             e->parameter_value.text;
    if (e->index == 0x1010 || e->index == 0x1011) {
      out.conflicts.push_back(
          what + ": store/restore parameters is a command, not a parameter; not written");
      continue;
    }
    if (e->index == od::kControlword || e->index == od::kTargetPosition) {
      out.conflicts.push_back(what +
                              ": the master sends this object cyclically (RPDO1); not written");
      continue;
    }
    const SdoStep* master = nullptr;  // the last write wins (0x1006 is written twice)
    for (std::size_t i = 0; i < master_steps.count && i < master_steps.steps.size(); ++i) {
      const SdoStep& s = master_steps.steps[i];
      if (!s.read && s.index == e->index && s.subindex == e->subindex) master = &s;
    }
    if (master != nullptr) {
      if ((e->parameter_value.bits & width_mask(master->size)) != master->value) {
        out.conflicts.push_back(what + ": the master writes " +
                                value_text(e->data_type, master->value, master->size) +
                                " from its configuration; not taken");
      }
      continue;
    }
    if (e->index >= 0x1400 && e->index <= 0x1BFF) {
      if (!e->has_default || e->default_value.bits != e->parameter_value.bits) {
        out.conflicts.push_back(
            what +
            ": the master owns the PDO configuration (0x1400-0x1BFF) and "
            "leaves this one at its default " +
            (e->has_default ? e->default_value.text : std::string("(none given)")) + "; not taken");
      }
      continue;
    }
    if (size == 0 || size > 4 || t == nullptr || !numeric(*t)) {
      out.errors.push_back(what + ": " + (t != nullptr ? type_text(*t) : hex(e->data_type, 4)) +
                           " cannot be written by an expedited SDO download (at most 4 bytes)");
      continue;
    }
    out.steps.push_back(SdoStep{false, e->index, e->subindex, static_cast<std::uint8_t>(size),
                                static_cast<std::uint32_t>(e->parameter_value.bits)});
  }
  return out;
}

}  // namespace tau::canopen

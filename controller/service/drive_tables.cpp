#include "drive_tables.hpp"

#include <algorithm>
#include <optional>
#include <cstdio>
#include <sstream>

#include "tau/canopen/objects.hpp"

namespace tau::service::detail {
namespace {

constexpr std::size_t kArms = 3;

std::string where(const std::string& source, const toml::node& n) {
  return source + ":" + std::to_string(n.source().begin.line);
}

std::string hex4(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X", static_cast<unsigned>(v));
  return b;
}

/// "0x6081" or "0x608F:1" (sub-index decimal or 0x hex); false when it is neither.
bool parse_object(const std::string& text, std::uint16_t& index, std::uint8_t& sub) {
  const auto number = [](const std::string& s, unsigned long max, unsigned long& out) {
    if (s.empty()) return false;
    const bool is_hex = s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X');
    const std::string digits = is_hex ? s.substr(2) : s;
    if (digits.empty() || digits.size() > 8) return false;
    for (const char c : digits) {
      if (is_hex ? std::isxdigit(static_cast<unsigned char>(c)) == 0
                 : std::isdigit(static_cast<unsigned char>(c)) == 0) {
        return false;
      }
    }
    out = std::stoul(digits, nullptr, is_hex ? 16 : 10);
    return out <= max;
  };
  const std::size_t colon = text.find(':');
  const std::string i = text.substr(0, colon);
  if (i.size() < 3 || i[0] != '0' || (i[1] != 'x' && i[1] != 'X')) return false;
  unsigned long iv = 0;
  unsigned long sv = 0;
  if (!number(i, 0xFFFF, iv)) return false;
  if (colon != std::string::npos && !number(text.substr(colon + 1), 0xFF, sv)) return false;
  index = static_cast<std::uint16_t>(iv);
  sub = static_cast<std::uint8_t>(sv);
  return true;
}

canopen::PdoMapping read_mapping(const toml::node& n, const std::string& source,
                                 const std::string& key, bool rpdo) {
  const toml::array* a = n.as_array();
  const std::string allowed = rpdo ? "0x6040, 0x607A, 0x60B1, 0x60B2"
                                   : "0x6041, 0x6064, 0x606C, 0x60F4, 0x6077, 0x6061, 0x603F";
  if (a == nullptr || a->empty() || a->size() > 8) {
    throw ConfigError(where(source, n) + ": " + key + " must be an array of 1 to 8 objects (" +
                      allowed + ")");
  }
  canopen::PdoMapping m;
  for (const toml::node& e : *a) {
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    const auto text = e.value<std::string>();
    if (!text || !parse_object(*text, index, sub) || sub != 0 ||
        canopen::pdo_object_bits(index, rpdo) == 0) {
      throw ConfigError(where(source, e) + ": " + key + ": " +
                        (text ? "'" + *text + "'" : std::string("an entry")) +
                        " is not an object the master " + (rpdo ? "sends" : "decodes") +
                        " (one of " + allowed + ", as strings)");
    }
    m.entries[m.count++] = {index, 0, static_cast<std::uint8_t>(canopen::pdo_object_bits(index, rpdo))};
  }
  return m;
}

/// One [drives.N.sdo] entry.
canopen::ParameterWrite read_parameter(const std::string& key, const toml::node& n,
                                       const std::string& source,
                                       const canopen::ObjectDictionaryFile* file) {
  canopen::ParameterWrite p;
  p.origin = where(source, n);
  if (!parse_object(key, p.index, p.subindex)) {
    throw ConfigError(p.origin + ": '" + key +
                      "' is not an object (\"0x6081\" or \"0x608F:1\", index in hex)");
  }
  const toml::node* value = &n;
  long long bytes = 0;
  if (const toml::table* t = n.as_table()) {
    for (const auto& [k, v] : *t) {
      if (k.str() != "value" && k.str() != "bytes") {
        throw ConfigError(where(source, v) + ": '" + std::string(k.str()) + "' in " + key +
                          " (expected value and bytes)");
      }
    }
    value = t->get("value");
    const toml::node* b = t->get("bytes");
    if (value == nullptr) throw ConfigError(p.origin + ": " + key + " has no value");
    if (b != nullptr) {
      // as_integer(): value<long long>() of a float converts it (undefined when out of range).
      const toml::value<std::int64_t>* bv = b->as_integer();
      if (bv == nullptr || bv->get() < 1 || bv->get() > 4) {
        throw ConfigError(where(source, *b) + ": " + key + " bytes must be 1 .. 4 (expedited SDO)");
      }
      bytes = bv->get();
    }
  }
  if (bytes == 0 && file != nullptr) {
    if (const canopen::OdEntry* e = file->find(p.index, p.subindex)) {
      bytes = canopen::data_type_size(e->data_type);
      if (bytes < 1 || bytes > 4) {
        throw ConfigError(p.origin + ": " + key + " is " + canopen::data_type_name(e->data_type) +
                          " in " + file->source + ": only 1..4-byte objects can be written");
      }
    }
  }
  if (bytes == 0) bytes = canopen::od::profile_object_size(p.index, p.subindex);
  if (bytes == 0) {
    throw ConfigError(p.origin + ": the size of " + key +
                      " is not known: give it as { value = .., bytes = 1..4 } or name the "
                      "drive's EDS/DCF with dcf =");
  }
  p.size = static_cast<std::uint8_t>(bytes);
  const toml::value<std::int64_t>* integer = value->as_integer();
  const long long lo = -(1LL << (8 * bytes - 1));
  const long long hi = (1LL << (8 * bytes)) - 1;
  const std::optional<long long> v =
      integer != nullptr ? std::optional<long long>(integer->get()) : std::nullopt;
  if (!v || *v < lo || *v > hi) {
    throw ConfigError(where(source, *value) + ": " + key + " must be an integer that fits in " +
                      std::to_string(bytes) + " bytes (" + std::to_string(lo) + " .. " +
                      std::to_string(hi) + ")");
  }
  const std::uint64_t mask = bytes >= 4 ? 0xFFFFFFFFULL : (1ULL << (8 * bytes)) - 1ULL;
  p.value = static_cast<std::uint32_t>(static_cast<std::uint64_t>(*v) & mask);
  return p;
}

/// The file named by `dcf`, relative to the directory of `source`.
std::string resolve(const std::string& path, const std::string& source) {
  if (path.empty() || path.front() == '/') return path;
  const std::size_t slash = source.rfind('/');
  return slash == std::string::npos ? path : source.substr(0, slash + 1) + path;
}

std::string joined(const std::vector<std::string>& lines, std::size_t max = 8) {
  std::string out;
  for (std::size_t i = 0; i < lines.size() && i < max; ++i) out += "\n  " + lines[i];
  if (lines.size() > max) out += "\n  (and " + std::to_string(lines.size() - max) + " more)";
  return out;
}

void read_drive(const toml::table& t, const std::string& source, canopen::DriveConfig& d,
                const std::string& name, std::string& file_path,
                std::optional<canopen::ObjectDictionaryFile>& file) {
  // The file first: [drives.N.sdo] takes sizes from it.
  if (const toml::node* n = t.get("dcf")) {
    const auto path = n->value<std::string>();
    if (!n->is_string() || path->empty()) {
      throw ConfigError(where(source, *n) + ": [" + name +
                        "] dcf must be the path of the drive's EDS or DCF");
    }
    file_path = resolve(*path, source);
    canopen::OdLoad load = canopen::load_object_dictionary(file_path, d.node_id);
    if (!load.ok()) {
      throw ConfigError(where(source, *n) + ": [" + name + "] dcf " + file_path + ":" +
                        joined(load.errors));
    }
    file = std::move(load.file);
  }
  for (const auto& [k, v] : t) {
    const std::string key(k.str());
    if (key == "dcf") {
      continue;
    } else if (key == "rpdo1") {
      d.rpdo1 = read_mapping(v, source, key, true);
    } else if (key == "tpdo1") {
      d.tpdo1 = read_mapping(v, source, key, false);
    } else if (key == "tpdo2") {
      d.tpdo2 = read_mapping(v, source, key, false);
    } else if (key == "sdo") {
      const toml::table* sdo = v.as_table();
      if (sdo == nullptr) {
        throw ConfigError(where(source, v) + ": [" + name + ".sdo] must be a table");
      }
      // In the order of the file (a TOML table is not ordered).
      std::vector<std::pair<std::string, const toml::node*>> entries;
      for (const auto& [ek, ev] : *sdo) entries.emplace_back(std::string(ek.str()), &ev);
      std::stable_sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
        const auto& x = a.second->source().begin;
        const auto& y = b.second->source().begin;
        return x.line != y.line ? x.line < y.line : x.column < y.column;
      });
      for (const auto& [ek, ev] : entries) {
        d.parameters.push_back(read_parameter(ek, *ev, source, file ? &*file : nullptr));
      }
    } else {
      throw ConfigError(where(source, v) + ": unknown key '" + key + "' in [" + name +
                        "] (expected dcf, rpdo1, tpdo1, tpdo2, sdo)");
    }
  }
}

void print_mapping(std::ostringstream& out, const char* key, const canopen::PdoMapping& m) {
  out << key << " = [";
  for (std::uint8_t e = 0; e < m.count; ++e) {
    out << (e == 0 ? " \"" : ", \"") << hex4(m.entries[e].index) << "\"";
  }
  out << " ]\n";
}

bool same(const canopen::PdoMapping& a, const canopen::PdoMapping& b) {
  if (a.count != b.count) return false;
  for (std::uint8_t e = 0; e < a.count; ++e) {
    if (a.entries[e].index != b.entries[e].index ||
        a.entries[e].subindex != b.entries[e].subindex || a.entries[e].bits != b.entries[e].bits) {
      return false;
    }
  }
  return true;
}

}  // namespace

DriveTables read_drive_tables(const toml::table& root, const std::string& source,
                              ServiceConfig& config) {
  DriveTables taken;
  const toml::table* drives = root["drives"].as_table();
  if (drives == nullptr) return taken;
  for (std::size_t arm = 1; arm <= kArms; ++arm) {
    const std::string key = std::to_string(arm);
    const toml::node* n = drives->get(key);
    if (n == nullptr) continue;
    const std::string name = "drives." + key;
    const toml::table* t = n->as_table();
    if (t == nullptr) throw ConfigError(where(source, *n) + ": [" + name + "] must be a table");
    canopen::DriveConfig& d = config.master.drives.at(arm - 1);
    read_drive(*t, source, d, name, config.drive_files.at(arm - 1), taken.files.at(arm - 1));
    taken.own_parameters.at(arm - 1) = d.parameters.size();
    taken.keys.push_back(key);
  }
  return taken;
}

void apply_drive_files(const DriveTables& tables, ServiceConfig& config) {
  for (std::size_t i = 0; i < kArms; ++i) {
    if (!tables.files.at(i)) continue;
    const canopen::ObjectDictionaryFile& file = *tables.files.at(i);
    canopen::DriveConfig& d = config.master.drives.at(i);
    const std::string name =
        "[drives." + std::to_string(i + 1) + "] dcf " + config.drive_files.at(i);
    if (d.parameters.size() > canopen::kMaxParameterWrites) continue;  // validate() says so
    // The DCF's values the master does not own, in file order, before [drives.N.sdo]'s.
    canopen::DriveConfig own = d;
    own.parameters.clear();
    const canopen::ParameterWrites from_file =
        canopen::parameter_writes(file, canopen::build_steps(own, config.master));
    std::vector<std::string> problems = from_file.conflicts;
    problems.insert(problems.end(), from_file.errors.begin(), from_file.errors.end());
    if (!problems.empty()) throw ConfigError(name + ":" + joined(problems));
    std::vector<canopen::ParameterWrite> all;
    for (const canopen::SdoStep& step : from_file.steps) {
      const canopen::OdEntry* e = file.find(step.index, step.subindex);
      all.push_back(
          {step.index, step.subindex, step.size, step.value,
           file.source + ":" + std::to_string(e != nullptr ? e->parameter_value.line : 0)});
    }
    all.insert(all.end(), d.parameters.begin(), d.parameters.end());
    d.parameters = std::move(all);
    if (d.parameters.size() > canopen::kMaxParameterWrites) continue;  // validate() says so
    // Everything the master will write and read, against the drive's dictionary. The
    // position limits (0x607D) come from the geometry at start-up: here stand-in values, so
    // that the drive's dictionary is checked to have them, writable, of their size.
    canopen::DriveConfig checked = d;
    if (config.position_limit_margin_deg >= 0.0) {
      checked.position_limit_min_counts = -1;
      checked.position_limit_max_counts = 1;
    }
    const std::vector<std::string> wrong =
        canopen::validate_writes(file, canopen::build_steps(checked, config.master));
    if (!wrong.empty()) throw ConfigError(name + ":" + joined(wrong));
  }
}

std::string print_drive_tables(const ServiceConfig& config) {
  std::ostringstream out;
  const canopen::DriveConfig defaults;
  for (std::size_t i = 0; i < kArms && i < config.master.drives.size(); ++i) {
    const canopen::DriveConfig& d = config.master.drives[i];
    const std::string& file = config.drive_files.at(i);
    const bool mappings = !same(d.rpdo1, defaults.rpdo1) || !same(d.tpdo1, defaults.tpdo1) ||
                          !same(d.tpdo2, defaults.tpdo2);
    if (mappings || !file.empty()) {
      out << "\n[drives." << i + 1 << "]  # arm " << i + 1 << "'s drive\n";
      if (!file.empty()) out << "dcf = " << toml::value<std::string>(file) << "\n";
      print_mapping(out, "rpdo1", d.rpdo1);
      print_mapping(out, "tpdo1", d.tpdo1);
      print_mapping(out, "tpdo2", d.tpdo2);
    }
    // The file's own writes come from the file again when this is read back.
    const std::string prefix = file.empty() ? std::string() : file + ":";
    std::vector<const canopen::ParameterWrite*> own;
    for (const canopen::ParameterWrite& p : d.parameters) {
      if (prefix.empty() || p.origin.compare(0, prefix.size(), prefix) != 0) own.push_back(&p);
    }
    if (!own.empty()) {
      out << "\n[drives." << i + 1 << ".sdo]  # arm " << i + 1 << ": its parameters, in order\n";
      for (const canopen::ParameterWrite* pp : own) {
        const canopen::ParameterWrite& p = *pp;
        out << "\"" << hex4(p.index) << ":" << int(p.subindex) << "\" = { value = " << p.value
            << ", bytes = " << int(p.size) << " }\n";
      }
    }
  }
  return out.str();
}

}  // namespace tau::service::detail

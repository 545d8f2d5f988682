#include "tau/canopen/eds.hpp"

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include "eds_types.hpp"
#include "hex.hpp"

namespace tau::canopen {

using namespace eds_detail;  // the data types (eds_types.hpp)

namespace {

struct Key {
  std::string name;  ///< upper case
  std::string value;
  int line = 0;
};

struct Section {
  std::string name;  ///< as written
  std::string id;    ///< upper case
  int line = 0;
  std::vector<Key> keys;
  [[nodiscard]] const Key* get(std::string_view key) const noexcept {
    for (const Key& k : keys) {
      if (k.name == key) return &k;
    }
    return nullptr;
  }
};

/// What one object section says beyond its values.
struct Object {
  const Section* section = nullptr;
  std::uint8_t type = 0x7;
  int sub_number = -1;   ///< SubNumber; -1 = not given
  int compact = -1;      ///< CompactSubObj; -1 = not given
  int sub_sections = 0;  ///< [xxxxsubN] sections seen
  bool ok = true;        ///< the section parsed (else its subs are not checked again)
};

class Parser {
 public:
  Parser(std::string_view source, std::uint8_t node_id, OdLoad& out) : source_(source), out_(out) {
    out_.file.source = std::string(source);
    out_.file.node_id = node_id;
  }

  void run(std::string_view text) {
    split(text);
    commissioning();
    object_lists();
    objects();
    std::stable_sort(out_.file.entries.begin(), out_.file.entries.end(),
                     [](const OdEntry& a, const OdEntry& b) { return a.line < b.line; });
  }

 private:
  void error(int line, const std::string& what) {
    out_.errors.push_back(source_ + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " +
                          what);
  }

  // --- INI layer: sections, key=value, ';' comment lines, keys and section names case-blind.
  void split(std::string_view text) {
    if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
    Section* current = nullptr;
    std::map<std::string, int> seen;  // section id -> its line
    int line_no = 0;
    while (!text.empty()) {
      const std::size_t nl = text.find('\n');
      const std::string_view raw = text.substr(0, nl);
      text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
      ++line_no;
      const std::string_view line = trim(raw);
      if (line.empty() || line.front() == ';') continue;
      if (line.front() == '[') {
        const std::string_view name =
            line.back() == ']' ? trim(line.substr(1, line.size() - 2)) : std::string_view{};
        if (name.empty()) {
          error(line_no, "expected a section header [name], got '" + std::string(line) + "'");
          current = nullptr;
          continue;
        }
        const std::string id = upper(name);
        if (const auto it = seen.find(id); it != seen.end()) {
          error(line_no, "duplicate section [" + std::string(name) + "] (first at line " +
                             std::to_string(it->second) + ")");
          current = nullptr;  // its keys are not read
          continue;
        }
        seen.emplace(id, line_no);
        sections_.push_back(Section{std::string(name), id, line_no, {}});
        current = &sections_.back();
        continue;
      }
      const std::size_t eq = line.find('=');
      if (eq == std::string_view::npos || trim(line.substr(0, eq)).empty()) {
        error(line_no, "expected key=value, got '" + std::string(line) + "'");
        continue;
      }
      if (current == nullptr) {
        if (sections_.empty()) error(line_no, "key=value before the first [section]");
        continue;  // in a duplicate section: reported there
      }
      Key k{upper(trim(line.substr(0, eq))), std::string(trim(line.substr(eq + 1))), line_no};
      if (const Key* first = current->get(k.name)) {
        error(line_no, "duplicate key '" + std::string(trim(line.substr(0, eq))) + "' in [" +
                           current->name + "] (first at line " + std::to_string(first->line) + ")");
        continue;
      }
      current->keys.push_back(std::move(k));
    }
  }

  [[nodiscard]] const Section* section(std::string_view id) const noexcept {
    for (const Section& s : sections_) {
      if (s.id == id) return &s;
    }
    return nullptr;
  }

  /// A plain unsigned number (no $NODEID) of at most `max`.
  std::optional<std::uint64_t> count(const Section& s, const Key& k, std::uint64_t max) {
    const auto n = parse_integer(k.value);
    if (!n || n->negative || n->magnitude > max) {
      error(k.line, "[" + s.name + "] " + k.name + "=" + k.value + " is not a number 0.." +
                        std::to_string(max));
      return std::nullopt;
    }
    return n->magnitude;
  }

  // --- [DeviceComissioning] (CiA 306 spells it with one m; the two-m form is accepted too).
  void commissioning() {
    const Section* s = section("DEVICECOMISSIONING");
    if (s == nullptr) s = section("DEVICECOMMISSIONING");
    std::uint8_t& node = out_.file.node_id;
    if (node > 127) {
      error(0, "node-ID " + std::to_string(node) + " is not 1..127");
      node = 0;
    }
    if (s == nullptr) return;
    out_.file.dcf = true;
    if (const Key* k = s->get("NODEID")) {
      if (const auto v = count(*s, *k, 127); v && *v != 0) {
        out_.file.dcf_node_id = static_cast<std::uint8_t>(*v);
        if (node == 0) {
          node = out_.file.dcf_node_id;
        } else if (node != out_.file.dcf_node_id) {
          error(k->line, "[" + s->name + "] NodeID=" + k->value + ": this DCF is for node " +
                             std::to_string(out_.file.dcf_node_id) + ", not for node " +
                             std::to_string(node));
        }
      }
    }
    if (const Key* k = s->get("BAUDRATE")) {
      if (const auto v = count(*s, *k, 1000)) {
        out_.file.dcf_baudrate_kbit = static_cast<std::uint32_t>(*v);
      }
    }
  }

  // --- [MandatoryObjects] [OptionalObjects] [ManufacturerObjects]: SupportedObjects=N, 1..N=index.
  void object_lists() {
    for (const char* id : {"MANDATORYOBJECTS", "OPTIONALOBJECTS", "MANUFACTUREROBJECTS"}) {
      const Section* s = section(id);
      if (s == nullptr) continue;
      const Key* n_key = s->get("SUPPORTEDOBJECTS");
      if (n_key == nullptr) {
        error(s->line, "[" + s->name + "] has no SupportedObjects=");
        continue;
      }
      const auto n = count(*s, *n_key, 0xFFFF);
      if (!n) continue;
      for (const Key& k : s->keys) {
        if (&k == n_key) continue;
        const auto i = parse_integer(k.name);
        if (!i || !i->decimal || i->negative || i->magnitude == 0 || i->magnitude > *n) {
          error(k.line, "[" + s->name + "] entry '" + k.name + "' is not 1..SupportedObjects (" +
                            std::to_string(*n) + ")");
          continue;
        }
        const auto index = parse_integer(k.value);
        if (!index || index->negative || index->magnitude == 0 || index->magnitude > 0xFFFF) {
          error(k.line, "[" + s->name + "] " + k.name + "=" + k.value + " is not an object index");
          continue;
        }
        const auto idx = static_cast<std::uint16_t>(index->magnitude);
        if (const auto it = listed_.find(idx); it != listed_.end()) {
          error(k.line, "[" + s->name + "] lists " + hex(idx, 4) + " again (first at line " +
                            std::to_string(it->second) + ")");
          continue;
        }
        listed_.emplace(idx, k.line);
      }
      for (std::uint64_t i = 1; i <= *n; ++i) {
        if (s->get(std::to_string(i)) == nullptr) {
          error(n_key->line, "[" + s->name + "] SupportedObjects=" + n_key->value + " but entry " +
                                 std::to_string(i) + "= is missing");
        }
      }
    }
  }

  // --- Values
  /// `k`'s value as type `t` (into `v`); false after reporting why not.
  bool value(const Section& s, const Key& k, const TypeInfo& t, OdValue& v) {
    v.text = k.value;
    v.line = k.line;
    v.bits = 0;
    if (!numeric(t)) return true;  // strings, DOMAIN, TIME_*: kept as text
    const auto bad = [&](const std::string& why) {
      error(k.line, "[" + s.name + "] " + k.name + "=" + k.value + ": " + why);
      return false;
    };
    std::string_view text = k.value;
    std::uint64_t add = 0;
    const std::string u = upper(text);
    if (const std::size_t at = u.find("$NODEID"); at != std::string::npos) {
      if (t.kind == Kind::kReal) return bad("$NODEID in a " + std::string(t.name));
      if (out_.file.node_id == 0) return bad("$NODEID needs a node-ID (none given, no DCF NodeID)");
      const std::string_view before = trim(text.substr(0, at));
      const std::string_view after = trim(text.substr(at + 7));
      std::string_view rest;
      if (before.empty() && after.empty()) {
        rest = "0";
      } else if (before.empty() && after.starts_with('+')) {
        rest = trim(after.substr(1));
      } else if (after.empty() && before.ends_with('+')) {
        rest = trim(before.substr(0, before.size() - 1));
      } else {
        return bad("only $NODEID, $NODEID+number and number+$NODEID are understood");
      }
      text = rest;
      add = out_.file.node_id;
    }
    if (t.kind == Kind::kReal) {
      const std::string z(text);
      char* end = nullptr;
      errno = 0;
      const double d = std::strtod(z.c_str(), &end);
      if (z.empty() || end != z.c_str() + z.size() || errno != 0 || !std::isfinite(d)) {
        return bad("not a " + std::string(t.name) + " number");
      }
      if (t.size == 4) {
        if (std::fabs(d) > FLT_MAX) return bad("out of range for REAL32");
        const auto f = static_cast<float>(d);
        std::uint32_t b = 0;
        std::memcpy(&b, &f, sizeof b);
        v.bits = b;
      } else {
        std::memcpy(&v.bits, &d, sizeof d);
      }
      return true;
    }
    auto n = parse_integer(text);
    if (!n) return bad("not a number (decimal, 0x hex or 0 octal)");
    if (add != 0) {
      if (n->negative) return bad("$NODEID with a negative number");
      if (n->magnitude > UINT64_MAX - add) return bad("out of range for " + std::string(t.name));
      n->magnitude += add;
    }
    const std::uint64_t mask = width_mask(t.size);
    const std::string range = "out of range for " + std::string(t.name);
    if (t.kind == Kind::kBool) {
      if (n->negative || n->magnitude > 1) return bad("a BOOLEAN is 0 or 1");
    } else if (t.kind == Kind::kUnsigned) {
      if (n->negative || n->magnitude > mask) return bad(range);
    } else {  // signed: decimal in the type's range, hex/octal also as the bit pattern
      const std::uint64_t max_positive = mask >> 1U;
      if (n->negative ? n->magnitude > max_positive + 1U
                      : n->magnitude > (n->decimal ? max_positive : mask)) {
        return bad(range);
      }
    }
    v.bits = (n->negative ? ~n->magnitude + 1U : n->magnitude) & mask;
    return true;
  }

  /// DataType, AccessType, PDOMapping and the values of a VAR (an object or a sub-index) from
  /// `s` into `e`; false after reporting.
  bool fill(const Section& s, OdEntry& e) {
    bool ok = true;
    const Key* type = s.get("DATATYPE");
    const Key* access = s.get("ACCESSTYPE");
    if (type == nullptr) {
      error(s.line, "[" + s.name + "] has no DataType=");
      return false;
    }
    const auto code = parse_integer(type->value);
    const TypeInfo* t = code && !code->negative && code->magnitude <= 0xFFFF
                            ? type_info(static_cast<std::uint16_t>(code->magnitude))
                            : nullptr;
    if (t == nullptr) {
      error(type->line, "[" + s.name + "] unknown DataType " + type->value);
      return false;
    }
    e.data_type = t->code;
    if (access == nullptr) {
      error(s.line, "[" + s.name + "] has no AccessType=");
      ok = false;
    } else {
      static constexpr std::pair<const char*, Access> kAccess[] = {
          {"RO", Access::kRo},   {"WO", Access::kWo},   {"RW", Access::kRw},
          {"RWR", Access::kRwr}, {"RWW", Access::kRww}, {"CONST", Access::kConst}};
      const std::string a_text = upper(access->value);
      const auto* a = std::find_if(std::begin(kAccess), std::end(kAccess),
                                   [&](const auto& p) { return a_text == p.first; });
      if (a == std::end(kAccess)) {
        error(access->line, "[" + s.name + "] unknown AccessType " + access->value +
                                " (ro, wo, rw, rwr, rww or const)");
        ok = false;
      } else {
        e.access = a->second;
      }
    }
    if (const Key* m = s.get("PDOMAPPING")) {
      const auto v = parse_integer(m->value);
      if (!v || v->negative || v->magnitude > 1) {
        error(m->line, "[" + s.name + "] PDOMapping=" + m->value + " must be 0 or 1");
        ok = false;
      } else {
        e.pdo_mapping = v->magnitude == 1;
      }
    }
    const auto take = [&](const char* key, bool& has, OdValue& v) {
      const Key* k = s.get(key);
      if (k == nullptr || (k->value.empty() && numeric(*t))) return;  // empty = not given
      if (value(s, *k, *t, v)) {
        has = true;
      } else {
        ok = false;
      }
    };
    take("DEFAULTVALUE", e.has_default, e.default_value);
    take("LOWLIMIT", e.has_low, e.low_limit);
    take("HIGHLIMIT", e.has_high, e.high_limit);
    take("PARAMETERVALUE", e.has_parameter, e.parameter_value);
    if (numeric(*t)) {
      if (e.has_low && e.has_high && less(*t, e.high_limit.bits, e.low_limit.bits)) {
        error(e.high_limit.line, "[" + s.name + "] HighLimit " + e.high_limit.text +
                                     " is below LowLimit " + e.low_limit.text);
        ok = false;
      }
      const auto check = [&](const char* what, bool has, const OdValue& v) {
        if (!has) return;
        if (e.has_low && less(*t, v.bits, e.low_limit.bits)) {
          error(v.line, "[" + s.name + "] " + what + " " + v.text + " is below LowLimit " +
                            e.low_limit.text);
          ok = false;
        }
        if (e.has_high && less(*t, e.high_limit.bits, v.bits)) {
          error(v.line, "[" + s.name + "] " + what + " " + v.text + " is above HighLimit " +
                            e.high_limit.text);
          ok = false;
        }
      };
      check("DefaultValue", e.has_default, e.default_value);
      check("ParameterValue", e.has_parameter, e.parameter_value);
    }
    return ok;
  }

  std::optional<std::uint8_t> object_type(const Section& s) {
    const Key* k = s.get("OBJECTTYPE");
    if (k == nullptr) return 0x7;  // CiA 306: VAR when not given
    const auto v = parse_integer(k->value);
    if (!v || v->negative ||
        (v->magnitude != 0x7 && v->magnitude != 0x8 && v->magnitude != 0x9 && v->magnitude != 0x0 &&
         v->magnitude != 0x2 && v->magnitude != 0x5 && v->magnitude != 0x6)) {
      error(k->line, "[" + s.name + "] unknown ObjectType " + k->value +
                         " (0x7 VAR, 0x8 ARRAY, 0x9 RECORD; 0x0, 0x2, 0x5, 0x6)");
      return std::nullopt;
    }
    return static_cast<std::uint8_t>(v->magnitude);
  }

  void add(const Section& s, std::uint16_t index, std::uint8_t sub, std::uint8_t type) {
    OdEntry e;
    e.index = index;
    e.subindex = sub;
    e.object_type = type;
    e.line = s.line;
    if (const Key* n = s.get("PARAMETERNAME")) e.name = n->value;
    if (fill(s, e)) out_.file.entries.push_back(std::move(e));
  }

  // --- Object sections [1018], sub-index sections [1018sub1], compact arrays.
  void objects() {
    std::map<std::uint16_t, Object> objects;
    std::vector<std::pair<const Section*, std::uint16_t>> subs;
    for (const Section& s : sections_) {
      if (s.id.size() < 4) continue;
      const auto index = parse_hex(std::string_view(s.id).substr(0, 4));
      if (!index) continue;  // [FileInfo], [DeviceInfo], [DummyUsage], ...
      const std::string_view rest = std::string_view(s.id).substr(4);
      const auto idx = static_cast<std::uint16_t>(*index);
      if (rest.empty()) {
        objects.emplace(idx, object(s, idx));
      } else if (rest.starts_with("SUB")) {
        subs.emplace_back(&s, idx);
      } else if (rest != "VALUE" && rest != "NAME" && rest != "DENOTATION") {
        error(s.line,
              "[" + s.name + "] is neither an object [xxxx] nor a sub-index [xxxxsubN] section");
      }
    }
    std::map<std::uint32_t, int> sub_seen;  // index << 8 | sub -> line
    for (const auto& [s, idx] : subs) {
      const auto sub = parse_hex(std::string_view(s->id).substr(7));
      if (!sub || *sub > 0xFF) {
        error(s->line, "[" + s->name + "] sub-index is not hex 0..FF");
        continue;
      }
      const auto it = objects.find(idx);
      if (it == objects.end()) {
        error(s->line, "[" + s->name + "] sub-index section without its object section [" +
                           hex(idx, 4).substr(2) + "]");
        continue;
      }
      Object& o = it->second;
      if (!o.ok) continue;
      if (o.type != 0x8 && o.type != 0x9) {
        error(s->line, "[" + s->name + "] sub-index section of " + hex(idx, 4) +
                           ", which is not an ARRAY or RECORD (line " +
                           std::to_string(o.section->line) + ")");
        continue;
      }
      const std::uint32_t key = (std::uint32_t{idx} << 8U) | *sub;
      if (const auto [at, inserted] = sub_seen.emplace(key, s->line); !inserted) {
        error(s->line, "[" + s->name + "] sub-index " + std::to_string(*sub) + " of " +
                           hex(idx, 4) + " again (first at line " + std::to_string(at->second) +
                           ")");
        continue;
      }
      ++o.sub_sections;
      const auto type = object_type(*s);
      if (!type) continue;
      if (*type != 0x7) {
        error(s->line, "[" + s->name + "] a sub-index must be ObjectType 0x7 (VAR)");
        continue;
      }
      add(*s, idx, static_cast<std::uint8_t>(*sub), o.type);
    }
    for (auto& [idx, o] : objects) {
      if (!o.ok) continue;
      if ((o.type == 0x8 || o.type == 0x9) && o.compact < 0 && o.sub_number != o.sub_sections) {
        error(o.section->line, "[" + o.section->name +
                                   "] SubNumber=" + std::to_string(o.sub_number) + " but " +
                                   std::to_string(o.sub_sections) + " sub-index sections");
      }
      if (idx >= 0x1000 && !listed_.contains(idx)) {
        error(o.section->line, "[" + o.section->name +
                                   "] is not listed in [MandatoryObjects], [OptionalObjects] or "
                                   "[ManufacturerObjects]");
      }
    }
    for (const auto& [idx, line] : listed_) {
      if (!objects.contains(idx)) {
        error(line, hex(idx, 4) + " is listed but has no section [" + hex(idx, 4).substr(2) + "]");
      }
    }
  }

  /// An object section: a VAR becomes an entry; an ARRAY/RECORD is checked and its compact
  /// sub-indices (CompactSubObj) made here.
  Object object(const Section& s, std::uint16_t idx) {
    Object o;
    o.section = &s;
    const auto type = object_type(s);
    if (!type) {
      o.ok = false;
      return o;
    }
    o.type = *type;
    if (o.type == 0x7) {
      add(s, idx, 0, 0x7);
      return o;
    }
    if (o.type != 0x8 && o.type != 0x9) return o;  // DOMAIN, DEFTYPE, DEFSTRUCT, NULL: no values
    if (const Key* k = s.get("SUBNUMBER")) {
      if (const auto v = count(s, *k, 256)) o.sub_number = static_cast<int>(*v);
    }
    if (const Key* k = s.get("COMPACTSUBOBJ")) {
      if (const auto v = count(s, *k, 254); v && *v != 0) o.compact = static_cast<int>(*v);
    }
    if (o.compact < 0 && o.sub_number < 0) {
      error(s.line, "[" + s.name + "] an ARRAY/RECORD needs SubNumber= (or CompactSubObj=)");
      o.ok = false;
      return o;
    }
    if (o.compact > 0) compact(s, idx, o);
    return o;
  }

  // CiA 306 compact storage: sub0 UNSIGNED8 ro = N, subs 1..N with the object's type, access,
  // PDOMapping and DefaultValue; [xxxxValue] NrOfEntries / sub=value overrides them (the
  // DefaultValue in an EDS, the ParameterValue in a DCF); [xxxxName] gives names.
  void compact(const Section& s, std::uint16_t idx, const Object& o) {
    OdEntry sub0;
    sub0.index = idx;
    sub0.object_type = o.type;
    sub0.name = "Highest sub-index supported";
    sub0.data_type = dt::kUnsigned8;
    sub0.has_default = true;
    sub0.default_value =
        OdValue{std::to_string(o.compact), static_cast<std::uint64_t>(o.compact), s.line};
    sub0.line = s.line;
    out_.file.entries.push_back(sub0);
    OdEntry base;
    base.index = idx;
    base.object_type = o.type;
    base.line = s.line;
    if (!fill(s, base)) return;
    if (const Key* n = s.get("PARAMETERNAME")) base.name = n->value;
    const std::string hex4 = upper(hex(idx, 4).substr(2));
    const Section* values = section(hex4 + "VALUE");
    const Section* names = section(hex4 + "NAME");
    const TypeInfo& t = *type_info(base.data_type);
    for (int i = 1; i <= o.compact; ++i) {
      OdEntry e = base;
      e.subindex = static_cast<std::uint8_t>(i);
      if (names != nullptr) {
        if (const Key* k = names->get(std::to_string(i))) e.name = k->value;
      }
      if (values != nullptr) {
        if (const Key* k = values->get(std::to_string(i))) {
          OdValue v;
          if (!value(*values, *k, t, v)) continue;
          if (out_.file.dcf) {
            e.parameter_value = v;
            e.has_parameter = true;
          } else {
            e.default_value = v;
            e.has_default = true;
          }
        }
      }
      out_.file.entries.push_back(std::move(e));
    }
    for (const Section* aux : {values, names}) {
      if (aux == nullptr) continue;
      for (const Key& k : aux->keys) {
        if (k.name == "NROFENTRIES") continue;
        const auto i = parse_integer(k.name);
        if (!i || !i->decimal || i->negative || i->magnitude == 0 ||
            i->magnitude > static_cast<std::uint64_t>(o.compact)) {
          error(k.line, "[" + aux->name + "] sub-index " + k.name + " is not 1..CompactSubObj (" +
                            std::to_string(o.compact) + ")");
        }
      }
    }
  }

  std::string source_;
  OdLoad& out_;
  std::vector<Section> sections_;
  std::map<std::uint16_t, int> listed_;  // object index -> line in its list
};

}  // namespace

bool writable(Access a) noexcept {
  return a == Access::kWo || a == Access::kRw || a == Access::kRwr || a == Access::kRww;
}
bool readable(Access a) noexcept {
  return a != Access::kWo;
}

const char* data_type_name(std::uint16_t type) noexcept {
  const TypeInfo* t = type_info(type);
  return t != nullptr ? t->name : "";
}

unsigned data_type_size(std::uint16_t type) noexcept {
  const TypeInfo* t = type_info(type);
  return t != nullptr ? t->size : 0;
}

const OdEntry* ObjectDictionaryFile::find(std::uint16_t index,
                                          std::uint8_t subindex) const noexcept {
  for (const OdEntry& e : entries) {
    if (e.index == index && e.subindex == subindex) return &e;
  }
  return nullptr;
}

bool ObjectDictionaryFile::has_object(std::uint16_t index) const noexcept {
  return std::any_of(entries.begin(), entries.end(),
                     [&](const OdEntry& e) { return e.index == index; });
}

OdLoad parse_object_dictionary(std::string_view text, std::string_view source,
                               std::uint8_t node_id) {
  OdLoad out;
  try {
    Parser(source, node_id, out).run(text);
  } catch (const std::exception& e) {  // std::bad_alloc: reported, not thrown through
    out.errors.push_back(std::string(source) + ": " + e.what());
  }
  return out;
}

OdLoad load_object_dictionary(const std::string& path, std::uint8_t node_id) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    OdLoad out;
    out.file.source = path;
    out.errors.push_back(path + ": cannot open the EDS/DCF file");
    return out;
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parse_object_dictionary(text.str(), path, node_id);
}

}  // namespace tau::canopen

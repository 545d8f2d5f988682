// The fake drive's EDS (drivers/fake/tau-fake-drive.eds) describes exactly its object
// dictionary: every entry with the same data type, access, PDO mapping and default value, and
// nothing else. The INI is read by a small parser here (the project's EDS parser is separate).
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>

#include "tau/fake/drive.hpp"

#ifndef TAU_FAKE_EDS
#error "TAU_FAKE_EDS must name drivers/fake/tau-fake-drive.eds"
#endif

namespace {

using tau::fake::Drive;
using tau::fake::DriveSpec;
using tau::fake::OdEntry;

using Section = std::map<std::string, std::string>;  // key (lower case) -> value
using Ini = std::map<std::string, Section>;          // section (upper case) -> keys

std::string trim(const std::string& s) {
  const std::size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const std::size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// CiA 306 INI: [section], key=value, ';' comments; section and key names are case-insensitive.
/// A duplicate section or key is a test failure.
Ini parse_ini(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot read " << path;
  Ini ini;
  Section* current = nullptr;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    line = trim(line);
    if (line.empty() || line[0] == ';') continue;
    if (line.front() == '[') {
      EXPECT_EQ(line.back(), ']') << path << ":" << number << ": " << line;
      const std::string name = upper(trim(line.substr(1, line.size() - 2)));
      EXPECT_EQ(ini.count(name), 0U) << path << ":" << number << ": duplicate [" << name << "]";
      current = &ini[name];
      continue;
    }
    const std::size_t eq = line.find('=');
    EXPECT_NE(eq, std::string::npos) << path << ":" << number << ": " << line;
    EXPECT_NE(current, nullptr) << path << ":" << number << ": key outside a section";
    if (eq == std::string::npos || current == nullptr) continue;
    const std::string key = lower(trim(line.substr(0, eq)));
    EXPECT_EQ(current->count(key), 0U) << path << ":" << number << ": duplicate key " << key;
    (*current)[key] = trim(line.substr(eq + 1));
  }
  return ini;
}

/// An EDS number: decimal, 0x hex or $NODEID+number.
long long eds_number(const std::string& text, unsigned node) {
  std::string t = text;
  long long base = 0;
  if (upper(t).rfind("$NODEID", 0) == 0) {
    base = node;
    t = trim(t.substr(7));
    if (t.empty()) return base;
    EXPECT_EQ(t[0], '+') << text;
    t = trim(t.substr(1));
  }
  std::size_t used = 0;
  const long long v = std::stoll(t, &used, 0);
  EXPECT_EQ(used, t.size()) << "not a number: '" << text << "'";
  return base + v;
}

std::string hex4(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04X", v);
  return b;
}

const std::string& key(const Ini& ini, const std::string& section, const std::string& k) {
  static const std::string missing = "(missing)";
  const auto s = ini.find(section);
  if (s == ini.end()) return missing;
  const auto v = s->second.find(k);
  return v == s->second.end() ? missing : v->second;
}

/// The value an entry holds after power-on, sign-extended for signed entries.
long long default_of(const OdEntry& e) {
  if (!e.is_signed) return e.default_value;
  const unsigned bits = 8U * e.size_bytes;
  const long long v = e.default_value;
  return bits < 64 && v >= (1LL << (bits - 1)) ? v - (1LL << bits) : v;
}

class FakeDriveEds : public ::testing::Test {
 protected:
  static constexpr std::uint8_t kNode = 5;  // $NODEID in the defaults

  static DriveSpec spec() {
    DriveSpec c;
    c.node_id = kNode;
    return c;
  }

  Ini eds_ = parse_ini(TAU_FAKE_EDS);
  Drive sut_{spec()};
};

TEST_F(FakeDriveEds, HasTheFileAndDeviceInfo) {
  EXPECT_EQ(key(eds_, "FILEINFO", "edsversion"), "4.0");
  EXPECT_EQ(key(eds_, "FILEINFO", "filename"), "tau-fake-drive.eds");
  const tau::fake::Identity id{};
  EXPECT_EQ(eds_number(key(eds_, "DEVICEINFO", "vendornumber"), kNode), id.vendor_id);
  EXPECT_EQ(eds_number(key(eds_, "DEVICEINFO", "productnumber"), kNode), id.product_code);
  EXPECT_EQ(eds_number(key(eds_, "DEVICEINFO", "revisionnumber"), kNode), id.revision);
  EXPECT_EQ(key(eds_, "DEVICEINFO", "nrofrxpdo"), "1");
  EXPECT_EQ(key(eds_, "DEVICEINFO", "nroftxpdo"), "2");
  EXPECT_EQ(key(eds_, "DEVICEINFO", "simplebootupslave"), "1");
}

// The object lists name every object of the drive once, and nothing else.
TEST_F(FakeDriveEds, ObjectListsNameEveryObjectOnce) {
  std::set<unsigned> drive_objects(Drive::kStringObjects.begin(), Drive::kStringObjects.end());
  for (std::size_t i = 0; i < sut_.od().size(); ++i) drive_objects.insert(sut_.od().at(i).index);
  std::multiset<unsigned> listed;
  for (const char* list : {"MANDATORYOBJECTS", "OPTIONALOBJECTS", "MANUFACTUREROBJECTS"}) {
    ASSERT_EQ(eds_.count(list), 1U) << "[" << list << "] missing";
    const long long n = eds_number(key(eds_, list, "supportedobjects"), kNode);
    EXPECT_EQ(static_cast<long long>(eds_.at(list).size()), n + 1) << list << " count";
    for (long long k = 1; k <= n; ++k) {
      const unsigned index =
          static_cast<unsigned>(eds_number(key(eds_, list, std::to_string(k)), kNode));
      listed.insert(index);
      const bool mandatory = std::string(list) == "MANDATORYOBJECTS";
      const bool manufacturer = std::string(list) == "MANUFACTUREROBJECTS";
      if (mandatory) {
        EXPECT_TRUE(index == 0x1000 || index == 0x1001 || index == 0x1018) << hex4(index);
      }
      if (manufacturer) {
        EXPECT_TRUE(index >= 0x2000 && index < 0x6000) << hex4(index);
      }
    }
  }
  EXPECT_EQ(std::set<unsigned>(listed.begin(), listed.end()), drive_objects);
  EXPECT_EQ(listed.size(), drive_objects.size()) << "an object listed twice";
}

// Every OD entry is in the EDS with the same type, access, PDO mapping and default.
TEST_F(FakeDriveEds, EveryDriveEntryIsDescribedExactly) {
  const auto& od = sut_.od();
  ASSERT_GT(od.size(), 50U);
  for (std::size_t i = 0; i < od.size(); ++i) {
    const OdEntry& e = od.at(i);
    std::size_t subs = 0;
    for (std::size_t j = 0; j < od.size(); ++j) subs += od.at(j).index == e.index ? 1 : 0;
    const std::string object = hex4(e.index);
    ASSERT_EQ(eds_.count(object), 1U) << "[" << object << "] missing";
    std::string section = object;
    if (subs == 1 && e.subindex == 0) {
      EXPECT_EQ(eds_number(key(eds_, object, "objecttype"), kNode), 0x7) << object << " is a VAR";
    } else {
      const long long type = eds_number(key(eds_, object, "objecttype"), kNode);
      EXPECT_TRUE(type == 0x8 || type == 0x9) << object << " is an ARRAY or RECORD";
      EXPECT_EQ(eds_number(key(eds_, object, "subnumber"), kNode), static_cast<long long>(subs))
          << object;
      char s[16];
      std::snprintf(s, sizeof s, "%sSUB%X", object.c_str(), e.subindex);
      section = s;
    }
    ASSERT_EQ(eds_.count(section), 1U) << "[" << section << "] missing";
    EXPECT_FALSE(key(eds_, section, "parametername").empty()) << section;
    EXPECT_EQ(eds_number(key(eds_, section, "datatype"), kNode),
              static_cast<long long>(tau::fake::data_type(e)))
        << section;
    EXPECT_EQ(key(eds_, section, "accesstype"),
              e.access == tau::fake::Access::kReadWrite ? "rw" : "ro")
        << section;
    EXPECT_EQ(eds_number(key(eds_, section, "pdomapping"), kNode), e.pdo_mappable ? 1 : 0)
        << section;
    EXPECT_EQ(eds_number(key(eds_, section, "defaultvalue"), kNode), default_of(e)) << section;
  }
}

// ... and every object section of the EDS is an entry of the drive (or one of its strings).
TEST_F(FakeDriveEds, EveryEdsEntryIsInTheDrive) {
  const DriveSpec c = spec();
  std::size_t entries = 0;
  for (const auto& [name, section] : eds_) {
    if (name.size() < 4 || !std::all_of(name.begin(), name.begin() + 4, ::isxdigit)) continue;
    const auto index = static_cast<std::uint16_t>(std::stoul(name.substr(0, 4), nullptr, 16));
    if (name.size() == 4 && section.count("subnumber") != 0) {  // an ARRAY/RECORD header
      std::size_t subs = 0;
      for (const auto& [other, unused] : eds_) {
        subs += other.size() > 4 && other.rfind(name + "SUB", 0) == 0 ? 1 : 0;
      }
      EXPECT_EQ(eds_number(section.at("subnumber"), c.node_id), static_cast<long long>(subs))
          << name;
      continue;
    }
    std::uint8_t sub = 0;
    if (name.size() > 4) {
      ASSERT_EQ(name.substr(4, 3), "SUB") << name;
      sub = static_cast<std::uint8_t>(std::stoul(name.substr(7), nullptr, 16));
    }
    ++entries;
    if (std::find(Drive::kStringObjects.begin(), Drive::kStringObjects.end(), index) !=
        Drive::kStringObjects.end()) {
      EXPECT_EQ(sub, 0) << name;
      EXPECT_EQ(eds_number(key(eds_, name, "datatype"), c.node_id), 0x0009) << name;
      EXPECT_EQ(eds_number(key(eds_, name, "pdomapping"), c.node_id), 0) << name;
      if (index == Drive::kLabelObject) {  // the one writable string, empty at power-on
        EXPECT_EQ(key(eds_, name, "accesstype"), "rw") << name;
        EXPECT_EQ(key(eds_, name, "defaultvalue"), "") << name;
        continue;
      }
      EXPECT_EQ(key(eds_, name, "accesstype"), "ro") << name;
      const tau::fake::Identity& id = c.identity;
      const char* text = index == 0x1008   ? id.device_name.data()
                         : index == 0x1009 ? id.hardware_version.data()
                                           : id.software_version.data();
      EXPECT_EQ(key(eds_, name, "defaultvalue"), text) << name;
      continue;
    }
    EXPECT_NE(sut_.od().find(index, sub), nullptr) << "[" << name << "] is not in the drive";
  }
  EXPECT_EQ(entries, sut_.od().size() + Drive::kStringObjects.size());
}

}  // namespace

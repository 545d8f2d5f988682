// The fake drive's EDS, generated at build time from its object dictionary
// (tools/tau-fake-drive, tau::fake::write_eds), read back with the master's own EDS parser
// (tau::canopen::load_object_dictionary): it parses without a message and describes exactly
// the drive's object dictionary, both ways (every entry with the same name, object type, data
// type, access, PDO mapping and default value, and nothing else), and the master's start-up
// writes and reads fit it (tau::canopen::validate_writes).
#include "tau/canopen/eds.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "tau/canopen/config.hpp"
#include "tau/canopen/configurator.hpp"
#include "tau/fake/drive.hpp"
#include "tau/fake/eds_writer.hpp"

#ifndef TAU_FAKE_EDS
#error "TAU_FAKE_EDS must name the generated tau-fake-drive.eds"
#endif

namespace {

namespace co = tau::canopen;
using tau::fake::Drive;
using tau::fake::DriveSpec;
using tau::fake::ObjectDictionary;
using tau::fake::OdEntry;

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// The keys of section [name] as written (from its header to the next one), "" when absent.
std::string section_text(const std::string& text, const std::string& name) {
  const std::string header = "\n[" + name + "]\n";
  const std::size_t at = text.find(header);
  if (at == std::string::npos) return {};
  const std::size_t begin = at + header.size();
  const std::size_t end = text.find("\n[", begin);
  return text.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
}

bool has_line(const std::string& section, const std::string& line) {
  return ("\n" + section).find("\n" + line + "\n") != std::string::npos;
}

std::string hex8(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}

std::string name_of(const co::OdEntry& e) {
  char b[24];
  std::snprintf(b, sizeof b, "0x%04X sub %u", e.index, e.subindex);
  return b;
}

class FakeDriveEds : public ::testing::Test {
 protected:
  // The file is generated for the default DriveSpec (node 1); parsing it for node 5 checks that
  // what depends on the node-ID is written as $NODEID+offset.
  static constexpr std::uint8_t kNode = 5;

  static DriveSpec spec() {
    DriveSpec c;
    c.node_id = kNode;
    return c;
  }

  std::string text_ = read_text(TAU_FAKE_EDS);
  co::OdLoad eds_ = co::load_object_dictionary(TAU_FAKE_EDS, kNode);
  Drive sut_{spec()};

  [[nodiscard]] const tau::fake::OdStringInfo* string_info(std::uint16_t index) const {
    for (std::size_t i = 0; i < sut_.od().string_count(); ++i) {
      if (sut_.od().string_at(i).index == index) return &sut_.od().string_at(i);
    }
    return nullptr;
  }
};

TEST_F(FakeDriveEds, ParsesWithoutAMessage) {
  ASSERT_FALSE(text_.empty()) << "cannot read " << TAU_FAKE_EDS;
  for (const std::string& e : eds_.errors) ADD_FAILURE() << e;
  EXPECT_FALSE(eds_.file.dcf);
  EXPECT_GT(eds_.file.entries.size(), 50U);
}

// The file is the generator's output for the default drive, byte for byte: nothing in it
// depends on the build (no date, no time, no path).
TEST_F(FakeDriveEds, IsTheWritersTextForTheDefaultDrive) {
  std::ostringstream again;
  tau::fake::write_eds(again, Drive{DriveSpec{}});
  EXPECT_EQ(again.str(), text_);
}

TEST_F(FakeDriveEds, HasTheFileAndDeviceInfo) {
  const std::string file_info = section_text(text_, "FileInfo");
  EXPECT_TRUE(has_line(file_info, "EDSVersion=4.0")) << file_info;
  EXPECT_TRUE(has_line(file_info, "FileName=tau-fake-drive.eds")) << file_info;
  const std::string device = section_text(text_, "DeviceInfo");
  const tau::fake::Identity id{};
  EXPECT_TRUE(has_line(device, "VendorNumber=" + hex8(id.vendor_id))) << device;
  EXPECT_TRUE(has_line(device, "ProductNumber=" + hex8(id.product_code))) << device;
  EXPECT_TRUE(has_line(device, "RevisionNumber=" + hex8(id.revision))) << device;
  EXPECT_TRUE(has_line(device, "ProductName=" + std::string(id.device_name.data()))) << device;
  EXPECT_TRUE(has_line(device, "NrOfRXPDO=1")) << device;
  EXPECT_TRUE(has_line(device, "NrOfTXPDO=2")) << device;
  EXPECT_TRUE(has_line(device, "SimpleBootUpSlave=1")) << device;
}

// The parser checks that every object is listed once and every listed object has a section;
// here, which list: CiA 306's mandatory three, the manufacturer's 0x2000-0x5FFF, the rest
// optional.
TEST_F(FakeDriveEds, ListsTheMandatoryAndManufacturerObjects) {
  EXPECT_EQ(section_text(text_, "MandatoryObjects"),
            "SupportedObjects=3\n1=0x1000\n2=0x1001\n3=0x1018\n");
  EXPECT_EQ(section_text(text_, "ManufacturerObjects"), "SupportedObjects=1\n1=0x2100\n");
  const std::string optional = section_text(text_, "OptionalObjects");
  EXPECT_TRUE(has_line(optional, "SupportedObjects=41")) << optional;
  EXPECT_FALSE(has_line(optional, "1=0x1000")) << optional;
}

// Every OD entry is in the EDS with the same name, object type, data type, access, PDO mapping
// and default (for node kNode).
TEST_F(FakeDriveEds, EveryDriveEntryIsDescribedExactly) {
  const ObjectDictionary& od = sut_.od();
  ASSERT_GT(od.size(), 50U);
  for (std::size_t i = 0; i < od.size(); ++i) {
    const OdEntry& e = od.at(i);
    char what[32];
    std::snprintf(what, sizeof what, "0x%04X sub %u", e.index, e.subindex);
    const co::OdEntry* f = eds_.file.find(e.index, e.subindex);
    ASSERT_NE(f, nullptr) << what << " is not in the EDS";
    EXPECT_EQ(f->name, od.info(i).name) << what;
    EXPECT_FALSE(f->name.empty()) << what;
    const auto* object = od.object(e.index);
    EXPECT_EQ(f->object_type, object != nullptr ? static_cast<std::uint8_t>(object->kind) : 0x7)
        << what;
    EXPECT_EQ(f->data_type, static_cast<std::uint16_t>(tau::fake::data_type(e))) << what;
    EXPECT_EQ(f->access,
              e.access == tau::fake::Access::kReadWrite ? co::Access::kRw : co::Access::kRo)
        << what;
    EXPECT_EQ(f->pdo_mapping, e.pdo_mappable) << what;
    ASSERT_TRUE(f->has_default) << what;
    EXPECT_EQ(f->default_value.bits, e.default_value) << what << " " << f->default_value.text;
    EXPECT_FALSE(f->has_low || f->has_high) << what << ": the drive declares no limits";
  }
}

// ... and the visible strings the drive serves itself: 0x1008/9/A with the identity's text,
// the label 0x2100 writable and empty at power-on.
TEST_F(FakeDriveEds, EveryStringObjectIsDescribedExactly) {
  ASSERT_EQ(sut_.od().string_count(), Drive::kStringObjects.size());
  for (const std::uint16_t index : Drive::kStringObjects) {
    const tau::fake::OdStringInfo* s = string_info(index);
    ASSERT_NE(s, nullptr) << index;
    const co::OdEntry* f = eds_.file.find(index, 0);
    ASSERT_NE(f, nullptr) << index;
    EXPECT_EQ(f->object_type, 0x7) << index;
    EXPECT_EQ(f->name, s->name) << index;
    EXPECT_EQ(f->data_type, co::dt::kVisibleString) << index;
    EXPECT_FALSE(f->pdo_mapping) << index;
    const bool label = index == Drive::kLabelObject;
    EXPECT_EQ(f->access, label ? co::Access::kRw : co::Access::kRo) << index;
    EXPECT_EQ(s->access, label ? tau::fake::Access::kReadWrite : tau::fake::Access::kReadOnly);
    EXPECT_EQ(f->default_value.text, sut_.string_object(index, 0)) << index;
  }
  const tau::fake::Identity& id = spec().identity;
  EXPECT_EQ(eds_.file.find(0x1008, 0)->default_value.text, id.device_name.data());
  EXPECT_EQ(eds_.file.find(0x1009, 0)->default_value.text, id.hardware_version.data());
  EXPECT_EQ(eds_.file.find(0x100A, 0)->default_value.text, id.software_version.data());
  EXPECT_EQ(eds_.file.find(Drive::kLabelObject, 0)->default_value.text, "");
}

// ... and every entry of the EDS is one of the drive's.
TEST_F(FakeDriveEds, EveryEdsEntryIsInTheDrive) {
  for (const co::OdEntry& f : eds_.file.entries) {
    const bool in_table = sut_.od().find(f.index, f.subindex) != nullptr;
    const bool a_string = f.subindex == 0 && string_info(f.index) != nullptr;
    EXPECT_TRUE(in_table || a_string) << name_of(f) << " (" << f.name << ") is not in the drive";
  }
  EXPECT_EQ(eds_.file.entries.size(), sut_.od().size() + sut_.od().string_count());
}

// What the master reads and writes at start-up (default mapping, SYNC supervision, the
// identity check) exists in the EDS with that size and access.
TEST_F(FakeDriveEds, TheMastersStartUpFitsIt) {
  co::DriveConfig drive;
  drive.node_id = kNode;
  const tau::fake::Identity id{};
  drive.vendor_id = id.vendor_id;
  drive.product_code = id.product_code;
  drive.revision = id.revision;
  co::MasterConfig master;
  master.drives.push_back(drive);
  master.sync_counter_overflow = 10;
  co::validate(master);
  const co::SdoSteps steps = co::build_steps(master.drives[0], master);
  ASSERT_GT(steps.count, 10U);
  for (const std::string& e : co::validate_writes(eds_.file, steps)) ADD_FAILURE() << e;
}

// The dictionary's own declarations: an entry of an ARRAY/RECORD needs its object declared, a
// VAR none; nothing twice.
TEST(FakeObjectDictionary, RefusesUndeclaredObjectsAndDuplicates) {
  using tau::fake::Access;
  using tau::fake::DataType;
  using tau::fake::ObjectKind;
  ObjectDictionary sut;
  sut.add(0x2000, 0, DataType::kUnsigned8, Access::kReadOnly, 0, "A VAR");
  EXPECT_EQ(sut.object(0x2000), nullptr);
  EXPECT_THROW(sut.add(0x2001, 1, DataType::kUnsigned8, Access::kReadOnly, 0, "x"),
               std::logic_error);
  EXPECT_THROW(sut.add_object(0x2000, "too late", ObjectKind::kRecord), std::logic_error);
  sut.add_object(0x2001, "A record", ObjectKind::kRecord);
  EXPECT_THROW(sut.add_object(0x2001, "again", ObjectKind::kArray), std::logic_error);
  sut.add(0x2001, 1, DataType::kInteger16, Access::kReadWrite, 0xFFFF, "B",
          tau::fake::kPdoMappable);
  ASSERT_NE(sut.find(0x2001, 1), nullptr);
  EXPECT_TRUE(sut.find(0x2001, 1)->is_signed);
  EXPECT_EQ(sut.find(0x2001, 1)->size_bytes, 2);
  EXPECT_TRUE(sut.find(0x2001, 1)->pdo_mappable);
  EXPECT_STREQ(sut.info(1).name, "B");
  EXPECT_THROW(sut.add(0x2001, 1, DataType::kInteger16, Access::kReadWrite, 0, "B"),
               std::logic_error);
  EXPECT_THROW(sut.add(0x2002, 0, DataType::kVisibleString, Access::kReadOnly, 0, "S"),
               std::logic_error);
  sut.add_string(0x2003, "S", Access::kReadOnly);
  EXPECT_THROW(sut.add_string(0x2003, "S", Access::kReadOnly), std::logic_error);
}

}  // namespace

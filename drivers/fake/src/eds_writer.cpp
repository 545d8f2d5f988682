// The fake drive's EDS from its object dictionary (see eds_writer.hpp). Sections and keys in
// the order CiA 306 lists them; objects in index order.
#include "tau/fake/eds_writer.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <iterator>
#include <ostream>
#include <string>
#include <vector>

namespace tau::fake {

namespace {

std::string format(const char* pattern, unsigned long long value) {
  char text[32];
  std::snprintf(text, sizeof text, pattern, value);
  return text;
}

std::string hex(std::uint32_t v) {
  return format("0x%llX", v);
}

/// A number as the hand-written EDS had it: small ones decimal, the rest hex.
std::string number(std::uint32_t v) {
  return v < 10 ? std::to_string(v) : hex(v);
}

std::string default_text(const OdEntry& e, const OdEntryInfo& info, std::uint8_t node_id) {
  if (info.node_relative) return "$NODEID+" + hex(e.default_value - node_id);
  if (!e.is_signed) return number(e.default_value);
  std::int64_t v = e.default_value;
  const unsigned bits = 8U * e.size_bytes;
  if (v >= (std::int64_t{1} << (bits - 1))) v -= std::int64_t{1} << bits;
  return std::to_string(v);
}

const char* access_text(Access a) {
  return a == Access::kReadWrite ? "rw" : "ro";
}

void write_var(std::ostream& out, const std::string& section, const char* name, DataType type,
               Access access, const std::string& default_value, bool pdo) {
  out << "\n[" << section << "]\n"
      << "ParameterName=" << name << "\n"
      << "ObjectType=0x7\n"
      << "DataType=" << format("0x%04llX", static_cast<unsigned>(type)) << "\n"
      << "AccessType=" << access_text(access) << "\n"
      << "DefaultValue=" << default_value << "\n"
      << "PDOMapping=" << (pdo ? 1 : 0) << "\n";
}

void write_file_info(std::ostream& out) {
  out << "; EDS (CiA 306) of the TAU fake CiA 402 servo drive (drivers/fake, tau-fake-drive).\n"
         "; Generated at build time from the drive's object dictionary (Drive::build_od(),\n"
         "; drivers/fake/src/drive.cpp) by tau-fake-drive-eds: edit the dictionary, not this.\n"
         "; tests/drivers/fake/eds_test.cpp reads it back with the master's EDS parser.\n"
         "; $NODEID: the node-ID given with --nodes. The default values are those of the default\n"
         "; DriveSpec (tau-fake-drive options such as --heartbeat-ms change 0x1017 etc.).\n"
         "\n[FileInfo]\n"
         "FileName=tau-fake-drive.eds\n"
         "FileVersion=1\n"
         "FileRevision=0\n"
         "EDSVersion=4.0\n"
         "Description=TAU fake CiA 402 servo drive (cyclic synchronous position)\n"
         "CreationTime=12:00PM\n"
         "CreationDate=12-17-2026\n"
         "CreatedBy=TAU robot controller project\n"
         "ModificationTime=12:00PM\n"
         "ModificationDate=12-17-2026\n"
         "ModifiedBy=TAU robot controller project\n";
}

void write_device_info(std::ostream& out, const Drive& drive) {
  const Identity& id = drive.config().identity;
  const ObjectDictionary& od = drive.od();
  unsigned rpdos = 0;
  unsigned tpdos = 0;
  for (std::size_t i = 0; i < od.size(); ++i) {
    const OdEntry& e = od.at(i);
    if (e.subindex != 0) continue;
    rpdos += e.index >= 0x1400 && e.index <= 0x15FF ? 1 : 0;
    tpdos += e.index >= 0x1800 && e.index <= 0x19FF ? 1 : 0;
  }
  out << "\n[DeviceInfo]\n"
      << "VendorName=TAU (simulated)\n"
      << "VendorNumber=" << format("0x%08llX", id.vendor_id) << "\n"
      << "ProductName=" << id.device_name.data() << "\n"
      << "ProductNumber=" << format("0x%08llX", id.product_code) << "\n"
      << "RevisionNumber=" << format("0x%08llX", id.revision) << "\n"
      << "OrderCode=tau-fake-drive\n";
  for (const int kbit : {10, 20, 50, 125, 250, 500, 800, 1000}) {
    out << "BaudRate_" << kbit << "=1\n";
  }
  out << "SimpleBootUpMaster=0\n"
      << "SimpleBootUpSlave=1\n"
      << "Granularity=8\n"
      << "DynamicChannelsSupported=0\n"
      << "GroupMessaging=0\n"
      << "NrOfRXPDO=" << rpdos << "\n"
      << "NrOfTXPDO=" << tpdos << "\n"
      << "LSS_Supported=0\n"
      << "\n[DummyUsage]\n";
  for (int type = 1; type <= 7; ++type) out << format("Dummy%04llX", type) << "=0\n";
}

/// Every object index of the drive (table and strings), ascending.
std::vector<std::uint16_t> object_indices(const ObjectDictionary& od) {
  std::vector<std::uint16_t> out;
  for (std::size_t i = 0; i < od.size(); ++i) out.push_back(od.at(i).index);
  for (std::size_t i = 0; i < od.string_count(); ++i) out.push_back(od.string_at(i).index);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// CiA 306: 0x1000, 0x1001 and 0x1018 are mandatory; 0x2000-0x5FFF are the manufacturer's.
void write_object_lists(std::ostream& out, const std::vector<std::uint16_t>& indices) {
  const auto is_mandatory = [](std::uint16_t i) {
    return i == 0x1000 || i == 0x1001 || i == 0x1018;
  };
  const auto is_manufacturer = [](std::uint16_t i) { return i >= 0x2000 && i < 0x6000; };
  const auto write_list = [&](const char* name, auto belongs) {
    std::vector<std::uint16_t> list;
    std::copy_if(indices.begin(), indices.end(), std::back_inserter(list), belongs);
    out << "\n[" << name << "]\nSupportedObjects=" << list.size() << "\n";
    for (std::size_t k = 0; k < list.size(); ++k) {
      out << k + 1 << "=" << format("0x%04llX", list[k]) << "\n";
    }
  };
  write_list("MandatoryObjects", is_mandatory);
  write_list("OptionalObjects",
             [&](std::uint16_t i) { return !is_mandatory(i) && !is_manufacturer(i); });
  write_list("ManufacturerObjects", is_manufacturer);
}

void write_object(std::ostream& out, const Drive& drive, std::uint16_t index) {
  const ObjectDictionary& od = drive.od();
  const std::string section = format("%04llX", index);
  for (std::size_t i = 0; i < od.string_count(); ++i) {
    const OdStringInfo& s = od.string_at(i);
    if (s.index != index) continue;
    write_var(out, section, s.name, DataType::kVisibleString, s.access,
              drive.string_object(index, 0), false);
    return;
  }
  std::vector<std::size_t> slots;
  for (std::size_t i = 0; i < od.size(); ++i) {
    if (od.at(i).index == index) slots.push_back(i);
  }
  const OdObjectInfo* object = od.object(index);
  if (object != nullptr) {
    out << "\n[" << section << "]\n"
        << "ParameterName=" << object->name << "\n"
        << "ObjectType=" << format("0x%llX", static_cast<unsigned>(object->kind)) << "\n"
        << "SubNumber=" << slots.size() << "\n";
  }
  for (const std::size_t slot : slots) {
    const OdEntry& e = od.at(slot);
    const OdEntryInfo& info = od.info(slot);
    write_var(out, object != nullptr ? section + format("sub%llX", e.subindex) : section, info.name,
              data_type(e), e.access, default_text(e, info, drive.node_id()), e.pdo_mappable);
  }
}

}  // namespace

void write_eds(std::ostream& out, const Drive& drive) {
  write_file_info(out);
  write_device_info(out, drive);
  const std::vector<std::uint16_t> indices = object_indices(drive.od());
  write_object_lists(out, indices);
  for (const std::uint16_t index : indices) write_object(out, drive, index);
}

}  // namespace tau::fake

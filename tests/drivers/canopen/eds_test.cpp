// Unit tests of the EDS/DCF reader (CiA 306): the fixtures under data/ (written for TAU), every
// error with its message, $NODEID, the DCF's parameter writes in file order, and the master's
// start-up steps (build_steps of a default configuration) against the drive's EDS.
#include "tau/canopen/eds.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace tau::canopen;

const std::string kEds = std::string(TAU_EDS_DATA_DIR) + "/drive.eds";
const std::string kDcf = std::string(TAU_EDS_DATA_DIR) + "/drive.dcf";

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& m : v) s += m + "\n";
  return s;
}

/// `body` after a list naming 0x2000 and 0x2001 (4 lines: body line 1 is file line 5).
std::string listed(const std::string& body) {
  return "[OptionalObjects]\nSupportedObjects=2\n1=0x2000\n2=0x2001\n" + body;
}

/// The single error of parsing `text` as "t.eds" for node 5.
std::string error_of(const std::string& text, std::uint8_t node = 5) {
  const OdLoad sut = parse_object_dictionary(text, "t.eds", node);
  EXPECT_EQ(sut.errors.size(), 1U) << joined(sut.errors);
  return sut.errors.empty() ? std::string() : sut.errors.front();
}

const char* const kVar2001 =
    "[2001]\nParameterName=Spare\nObjectType=0x7\nDataType=0x0005\nAccessType=rw\n";

MasterConfig master_config() {
  MasterConfig c;
  c.drives.push_back(DriveConfig{});
  c.drives[0].node_id = 3;
  return c;
}

// --- the good files

TEST(EdsParse, DriveEdsHasEveryObjectWithItsTypeAccessAndValues) {
  const OdLoad sut = load_object_dictionary(kEds, 5);

  ASSERT_TRUE(sut.ok()) << joined(sut.errors);
  const ObjectDictionaryFile& f = sut.file;
  EXPECT_FALSE(f.dcf);
  EXPECT_EQ(f.node_id, 5);
  const OdEntry* mode = f.find(0x6060, 0);
  ASSERT_NE(mode, nullptr);
  EXPECT_EQ(mode->name, "Modes of operation");
  EXPECT_EQ(mode->data_type, dt::kInteger8);
  EXPECT_EQ(mode->access, Access::kRw);
  EXPECT_TRUE(mode->pdo_mapping);
  EXPECT_TRUE(mode->has_low && mode->has_high);
  EXPECT_EQ(mode->low_limit.bits, 0xFCU);  // -4 as the INTEGER8 byte
  EXPECT_EQ(mode->high_limit.bits, 10U);
  const OdEntry* vendor = f.find(0x1018, 1);
  ASSERT_NE(vendor, nullptr);
  EXPECT_EQ(vendor->object_type, 0x9);
  EXPECT_EQ(vendor->access, Access::kRo);
  EXPECT_EQ(vendor->default_value.bits, 0xABU);
  EXPECT_EQ(f.find(0x60C2, 2)->default_value.bits, 0xFDU);  // -3
  EXPECT_EQ(f.find(0x6066, 0)->default_value.bits, 8U);     // "010" is octal
  EXPECT_EQ(f.find(0x1008, 0)->default_value.text, "TAU test drive");
  EXPECT_EQ(f.find(0x1008, 0)->access, Access::kConst);
  EXPECT_EQ(f.find(0x6040, 0)->access, Access::kRww);
  EXPECT_EQ(f.find(0x2001, 0)->low_limit.bits, 0xFC18U);  // -1000 as INTEGER16
  EXPECT_FALSE(f.has_object(0x6502 + 1));
  // lower-case keys, "ACCESSTYPE = RW", lower-case section names [1a01], [1a01sub0]
  EXPECT_EQ(f.find(0x6081, 0)->access, Access::kRw);
  EXPECT_EQ(f.find(0x6081, 0)->name, "Profile velocity");
  EXPECT_EQ(f.find(0x1A01, 0)->data_type, dt::kUnsigned8);
  EXPECT_EQ(f.find(0x1A01, 1)->default_value.bits, 0x606C0020U);
  // the file's order
  for (std::size_t i = 1; i < f.entries.size(); ++i)
    EXPECT_LT(f.entries[i - 1].line, f.entries[i].line);
}

TEST(EdsParse, NodeIdIsAddedToNodeIdValues) {
  const OdLoad sut = load_object_dictionary(kEds, 5);

  ASSERT_TRUE(sut.ok()) << joined(sut.errors);
  EXPECT_EQ(sut.file.find(0x1014, 0)->default_value.text, "$NODEID+0x80");
  EXPECT_EQ(sut.file.find(0x1014, 0)->default_value.bits, 0x85U);
  EXPECT_EQ(sut.file.find(0x1400, 1)->default_value.bits, 0x205U);
  EXPECT_EQ(sut.file.find(0x1800, 1)->default_value.bits, 0x40000185U);
  EXPECT_EQ(sut.file.find(0x1401, 1)->default_value.bits, 0x80000305U);
}

TEST(EdsParse, NodeIdFormsAndTheirErrors) {
  const auto value_of = [](const std::string& v, std::uint8_t node) {
    const OdLoad l = parse_object_dictionary(
        listed("[2000]\nDataType=0x0007\nAccessType=rw\nDefaultValue=" + v + "\n" + kVar2001),
        "t.eds", node);
    EXPECT_TRUE(l.ok()) << joined(l.errors);
    return l.ok() ? l.file.find(0x2000, 0)->default_value.bits : 0U;
  };
  EXPECT_EQ(value_of("$NODEID+0x180", 1), 0x181U);
  EXPECT_EQ(value_of("$NODEID + 0x180", 127), 0x1FFU);
  EXPECT_EQ(value_of("0x180+$NODEID", 2), 0x182U);
  EXPECT_EQ(value_of("$nodeid+384", 2), 0x182U);
  EXPECT_EQ(value_of("$NODEID", 9), 9U);

  EXPECT_EQ(
      error_of(
          listed("[2000]\nDataType=0x0007\nAccessType=rw\nDefaultValue=$NODEID+0x180\n") + kVar2001,
          0),
      "t.eds:8: [2000] DEFAULTVALUE=$NODEID+0x180: $NODEID needs a node-ID (none given, no "
      "DCF NodeID)");
  EXPECT_EQ(error_of(listed("[2000]\nDataType=0x0007\nAccessType=rw\nDefaultValue=$NODEID*2\n") +
                     kVar2001),
            "t.eds:8: [2000] DEFAULTVALUE=$NODEID*2: only $NODEID, $NODEID+number and "
            "number+$NODEID are understood");
  EXPECT_EQ(error_of(listed("[2000]\nDataType=0x0005\nAccessType=rw\nDefaultValue=$NODEID+0xFF\n") +
                     kVar2001),
            "t.eds:8: [2000] DEFAULTVALUE=$NODEID+0xFF: out of range for UNSIGNED8");
}

TEST(EdsParse, DcfGivesItsNodeIdAndBaudrate) {
  const OdLoad sut = load_object_dictionary(kDcf, 0);

  ASSERT_TRUE(sut.ok()) << joined(sut.errors);
  EXPECT_TRUE(sut.file.dcf);
  EXPECT_EQ(sut.file.dcf_node_id, 3);
  EXPECT_EQ(sut.file.node_id, 3);  // $NODEID evaluated with the DCF's node-ID
  EXPECT_EQ(sut.file.dcf_baudrate_kbit, 1000U);
  EXPECT_EQ(sut.file.find(0x1014, 0)->parameter_value.bits, 0x83U);
  EXPECT_EQ(sut.file.find(0x2001, 0)->parameter_value.bits, 0xFF38U);  // -200
}

TEST(EdsParse, DcfForAnotherNodeIsRefused) {
  const OdLoad sut = load_object_dictionary(kDcf, 4);

  ASSERT_EQ(sut.errors.size(), 1U) << joined(sut.errors);
  EXPECT_EQ(sut.errors[0],
            kDcf + ":8: [DeviceComissioning] NodeID=3: this DCF is for node 3, not for node 4");
}

TEST(EdsParse, CompactArrayGetsItsSubIndices) {
  const std::string text =
      "[OptionalObjects]\nSupportedObjects=1\n1=0x1016\n"
      "[1016]\nParameterName=Consumer heartbeat time\nObjectType=0x8\nDataType=0x0007\n"
      "AccessType=rw\nDefaultValue=0\nCompactSubObj=3\n"
      "[1016Value]\nNrOfEntries=1\n2=0x007F0064\n"
      "[1016Name]\nNrOfEntries=1\n1=Master\n";

  const OdLoad eds = parse_object_dictionary(text, "t.eds", 5);
  const OdLoad dcf = parse_object_dictionary("[DeviceComissioning]\nNodeID=5\n" + text, "t.dcf", 5);

  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  ASSERT_TRUE(dcf.ok()) << joined(dcf.errors);
  EXPECT_EQ(eds.file.find(0x1016, 0)->default_value.bits, 3U);
  EXPECT_EQ(eds.file.find(0x1016, 0)->access, Access::kRo);
  EXPECT_EQ(eds.file.find(0x1016, 1)->name, "Master");
  EXPECT_EQ(eds.file.find(0x1016, 3)->access, Access::kRw);
  EXPECT_EQ(eds.file.find(0x1016, 2)->default_value.bits, 0x007F0064U);  // an EDS: the default
  EXPECT_FALSE(eds.file.find(0x1016, 2)->has_parameter);
  EXPECT_EQ(dcf.file.find(0x1016, 2)->parameter_value.bits, 0x007F0064U);  // a DCF: the value
  EXPECT_EQ(dcf.file.find(0x1016, 4), nullptr);
}

TEST(EdsParse, NumbersInTheirRanges) {
  const auto parse = [](const char* type, const char* value) {
    return parse_object_dictionary(
        listed(std::string("[2000]\nDataType=") + type + "\nAccessType=rw\nDefaultValue=" + value +
               "\n" + kVar2001),
        "t.eds", 5);
  };
  EXPECT_EQ(parse("0x0002", "-128").file.find(0x2000, 0)->default_value.bits, 0x80U);
  EXPECT_EQ(parse("0x0002", "0xFF").file.find(0x2000, 0)->default_value.bits,
            0xFFU);  // bit pattern
  EXPECT_EQ(parse("0x0006", "0xFFFF").file.find(0x2000, 0)->default_value.bits, 0xFFFFU);
  EXPECT_EQ(parse("0x0004", "-2147483648").file.find(0x2000, 0)->default_value.bits, 0x80000000U);
  EXPECT_EQ(parse("0x0015", "-1").file.find(0x2000, 0)->default_value.bits, ~0ULL);
  EXPECT_EQ(parse("0x001B", "0xFFFFFFFFFFFFFFFF").file.find(0x2000, 0)->default_value.bits, ~0ULL);
  EXPECT_EQ(parse("0x0008", "1.5").file.find(0x2000, 0)->default_value.bits, 0x3FC00000U);
  EXPECT_EQ(parse("0x0001", "1").file.find(0x2000, 0)->default_value.bits, 1U);
  EXPECT_EQ(parse("0x0005", "0").file.find(0x2000, 0)->default_value.bits, 0U);
  EXPECT_FALSE(parse("0x0005", "").file.find(0x2000, 0)->has_default);  // empty: not given

  const auto error = [](const char* type, const char* value) {
    return error_of(listed(std::string("[2000]\nDataType=") + type +
                           "\nAccessType=rw\nDefaultValue=" + value + "\n" + kVar2001));
  };
  EXPECT_EQ(error("0x0005", "0x100"),
            "t.eds:8: [2000] DEFAULTVALUE=0x100: out of range for UNSIGNED8");
  EXPECT_EQ(error("0x0002", "200"), "t.eds:8: [2000] DEFAULTVALUE=200: out of range for INTEGER8");
  EXPECT_EQ(error("0x0002", "-129"),
            "t.eds:8: [2000] DEFAULTVALUE=-129: out of range for INTEGER8");
  EXPECT_EQ(error("0x0006", "-1"), "t.eds:8: [2000] DEFAULTVALUE=-1: out of range for UNSIGNED16");
  EXPECT_EQ(error("0x0007", "0x100000000"),
            "t.eds:8: [2000] DEFAULTVALUE=0x100000000: out of range for UNSIGNED32");
  EXPECT_EQ(error("0x001B", "0x10000000000000000"),
            "t.eds:8: [2000] DEFAULTVALUE=0x10000000000000000: not a number (decimal, 0x hex or 0 "
            "octal)");
  EXPECT_EQ(error("0x0007", "12ab"),
            "t.eds:8: [2000] DEFAULTVALUE=12ab: not a number (decimal, 0x hex or 0 octal)");
  EXPECT_EQ(error("0x0007", "09"),
            "t.eds:8: [2000] DEFAULTVALUE=09: not a number (decimal, 0x hex or 0 octal)");
  EXPECT_EQ(error("0x0001", "2"), "t.eds:8: [2000] DEFAULTVALUE=2: a BOOLEAN is 0 or 1");
  EXPECT_EQ(error("0x0008", "1e39"), "t.eds:8: [2000] DEFAULTVALUE=1e39: out of range for REAL32");
  EXPECT_EQ(error("0x0008", "fast"), "t.eds:8: [2000] DEFAULTVALUE=fast: not a REAL32 number");
}

// --- every error with its message

TEST(EdsErrors, IniSyntax) {
  EXPECT_EQ(
      error_of("x=1\n" + listed(std::string("[2000]\nDataType=7\nAccessType=ro\n") + kVar2001)),
      "t.eds:1: key=value before the first [section]");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\njunk\n") + kVar2001)),
            "t.eds:8: expected key=value, got 'junk'");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\n") + kVar2001 +
                            "[2002\nDataType=7\n")),
            "t.eds:13: expected a section header [name], got '[2002'");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\n=3\n") + kVar2001)),
            "t.eds:8: expected key=value, got '=3'");
}

TEST(EdsErrors, DuplicateSectionAndKey) {
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\n") + kVar2001 +
                            "[2000]\nDataType=5\n")),
            "t.eds:13: duplicate section [2000] (first at line 5)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\n") + kVar2001 +
                            "[MANDATORYOBJECTS]\nSupportedObjects=0\n[mandatoryobjects]\n")),
            "t.eds:15: duplicate section [mandatoryobjects] (first at line 13)");
  EXPECT_EQ(
      error_of(listed(std::string("[2000]\nDataType=7\nAccessType=ro\nDATATYPE=5\n") + kVar2001)),
      "t.eds:8: duplicate key 'DATATYPE' in [2000] (first at line 6)");
}

TEST(EdsErrors, ObjectsAndSubIndices) {
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=0x0099\nAccessType=rw\n") + kVar2001)),
            "t.eds:6: [2000] unknown DataType 0x0099");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=0x0017\nAccessType=rw\n") + kVar2001)),
            "t.eds:6: [2000] unknown DataType 0x0017");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=readwrite\n") + kVar2001)),
            "t.eds:7: [2000] unknown AccessType readwrite (ro, wo, rw, rwr, rww or const)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nAccessType=rw\n") + kVar2001)),
            "t.eds:5: [2000] has no DataType=");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\n") + kVar2001)),
            "t.eds:5: [2000] has no AccessType=");
  EXPECT_EQ(
      error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\nPDOMapping=2\n") + kVar2001)),
      "t.eds:8: [2000] PDOMapping=2 must be 0 or 1");
  EXPECT_EQ(
      error_of(
          listed(std::string("[2000]\nObjectType=0x4\nDataType=7\nAccessType=rw\n") + kVar2001)),
      "t.eds:6: [2000] unknown ObjectType 0x4 (0x7 VAR, 0x8 ARRAY, 0x9 RECORD; 0x0, 0x2, 0x5, "
      "0x6)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[2002sub1]\nDataType=7\nAccessType=rw\n")),
            "t.eds:13: [2002sub1] sub-index section without its object section [2002]");
  EXPECT_EQ(
      error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                      "[2000sub1]\nDataType=7\nAccessType=rw\n")),
      "t.eds:13: [2000sub1] sub-index section of 0x2000, which is not an ARRAY or RECORD (line 5)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nObjectType=0x8\n") + kVar2001)),
            "t.eds:5: [2000] an ARRAY/RECORD needs SubNumber= (or CompactSubObj=)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nObjectType=0x8\nSubNumber=2\n") + kVar2001 +
                            "[2000sub0]\nDataType=5\nAccessType=ro\nDefaultValue=1\n")),
            "t.eds:5: [2000] SubNumber=2 but 1 sub-index sections");
  EXPECT_EQ(error_of(listed(
                std::string("[2000]\nObjectType=0x8\nSubNumber=1\n") + kVar2001 +
                "[2000sub0]\nDataType=5\nAccessType=ro\n[2000sub00]\nDataType=5\nAccessType=ro\n")),
            "t.eds:16: [2000sub00] sub-index 0 of 0x2000 again (first at line 13)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nObjectType=0x8\nSubNumber=0\n") + kVar2001 +
                            "[2000subX]\nDataType=5\nAccessType=ro\n")),
            "t.eds:13: [2000subX] sub-index is not hex 0..FF");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[2000Info]\nx=1\n")),
            "t.eds:13: [2000Info] is neither an object [xxxx] nor a sub-index [xxxxsubN] section");
}

TEST(EdsErrors, ObjectLists) {
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[2002]\nDataType=7\nAccessType=rw\n")),
            "t.eds:13: [2002] is not listed in [MandatoryObjects], [OptionalObjects] or "
            "[ManufacturerObjects]");
  EXPECT_EQ(error_of(listed(kVar2001)), "t.eds:3: 0x2000 is listed but has no section [2000]");
  EXPECT_EQ(error_of("[OptionalObjects]\nSupportedObjects=2\n1=0x2000\n" +
                     std::string("[2000]\nDataType=7\nAccessType=rw\n")),
            "t.eds:2: [OptionalObjects] SupportedObjects=2 but entry 2= is missing");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[ManufacturerObjects]\nSupportedObjects=1\n1=0x2000\n")),
            "t.eds:15: [ManufacturerObjects] lists 0x2000 again (first at line 3)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[ManufacturerObjects]\nSupportedObjects=0\n1=0x2002\n")),
            "t.eds:15: [ManufacturerObjects] entry '1' is not 1..SupportedObjects (0)");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001 +
                            "[ManufacturerObjects]\n")),
            "t.eds:13: [ManufacturerObjects] has no SupportedObjects=");
}

TEST(EdsErrors, LimitsAndParameterValues) {
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=3\nAccessType=rw\nLowLimit=-10\n"
                                        "HighLimit=10\nParameterValue=11\n") +
                            kVar2001)),
            "t.eds:10: [2000] ParameterValue 11 is above HighLimit 10");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=3\nAccessType=rw\nLowLimit=-10\n"
                                        "HighLimit=10\nDefaultValue=-11\n") +
                            kVar2001)),
            "t.eds:10: [2000] DefaultValue -11 is below LowLimit -10");
  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=3\nAccessType=rw\nLowLimit=5\n"
                                        "HighLimit=-5\n") +
                            kVar2001)),
            "t.eds:9: [2000] HighLimit -5 is below LowLimit 5");
  EXPECT_EQ(error_of("[DeviceComissioning]\nNodeID=200\n" +
                         listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001),
                     0),
            "t.eds:2: [DeviceComissioning] NODEID=200 is not a number 0..127");
}

TEST(EdsErrors, EveryErrorOfAFileIsReported) {
  const OdLoad sut = parse_object_dictionary(
      listed("[2000]\nDataType=0x0099\nAccessType=rw\n[2001]\nDataType=5\nAccessType=xx\n"),
      "t.eds", 5);

  ASSERT_EQ(sut.errors.size(), 2U) << joined(sut.errors);
  EXPECT_EQ(sut.errors[0], "t.eds:6: [2000] unknown DataType 0x0099");
  EXPECT_EQ(sut.errors[1],
            "t.eds:10: [2001] unknown AccessType xx (ro, wo, rw, rwr, rww or const)");
}

TEST(EdsErrors, NoFileAndBadNodeId) {
  const OdLoad missing = load_object_dictionary("/nonexistent/drive.eds", 5);
  ASSERT_EQ(missing.errors.size(), 1U);
  EXPECT_EQ(missing.errors[0], "/nonexistent/drive.eds: cannot open the EDS/DCF file");

  EXPECT_EQ(error_of(listed(std::string("[2000]\nDataType=7\nAccessType=rw\n") + kVar2001), 200),
            "t.eds: node-ID 200 is not 1..127");
}

// --- the master's steps against the drive's EDS

TEST(EdsValidate, DefaultStartUpStepsFitTheDriveEds) {
  const OdLoad eds = load_object_dictionary(kEds, 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  const MasterConfig c = master_config();

  EXPECT_EQ(joined(validate_writes(eds.file, build_steps(c.drives[0], c))), "");
}

TEST(EdsValidate, StartUpStepsWithIdentityCounterAndNoMappingFitTheDriveEds) {
  const OdLoad eds = load_object_dictionary(kEds, 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  MasterConfig c = master_config();
  c.drives[0].vendor_id = 0xAB;
  c.drives[0].product_code = 0x1234;
  c.drives[0].revision = 0x00010002;
  c.sync_counter_overflow = 10;
  c.write_pdo_mapping = false;
  c.drives[0].tpdo2_every_n_syncs = 0;

  EXPECT_EQ(joined(validate_writes(eds.file, build_steps(c.drives[0], c))), "");
}

TEST(EdsValidate, FileWithout6060IsReported) {
  const std::string text =
      replaced(replaced(read(kEds), "18=0x6060", "18=0x2000"), "[6060]", "[2000]");
  const OdLoad eds = parse_object_dictionary(text, "drive.eds", 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  const MasterConfig c = master_config();

  const std::vector<std::string> sut = validate_writes(eds.file, build_steps(c.drives[0], c));

  ASSERT_EQ(sut.size(), 1U) << joined(sut);
  EXPECT_EQ(sut[0], "node 3: write 0x6060:0 = 8: no object 0x6060 in drive.eds");
}

TEST(EdsValidate, ReadOnly6060IsReported) {
  const std::string text =
      replaced(read(kEds), "Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=rw",
               "Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=ro");
  const OdLoad eds = parse_object_dictionary(text, "drive.eds", 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  const MasterConfig c = master_config();

  const std::vector<std::string> sut = validate_writes(eds.file, build_steps(c.drives[0], c));

  ASSERT_EQ(sut.size(), 1U) << joined(sut);
  EXPECT_EQ(sut[0],
            "node 3: write 0x6060:0 = 8 (Modes of operation): drive.eds:617 declares it ro, not "
            "writable");
}

TEST(EdsValidate, SizeReadAccessSubIndexAndLimits) {
  const OdLoad eds = load_object_dictionary(kEds, 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  SdoSteps steps;
  steps.steps[steps.count++] = SdoStep{false, 0x6066, 0, 4, 10};    // UNSIGNED16 written as 4 bytes
  steps.steps[steps.count++] = SdoStep{true, 0x6041, 0, 2, 0};      // fine
  steps.steps[steps.count++] = SdoStep{false, 0x6041, 0, 2, 0};     // ro
  steps.steps[steps.count++] = SdoStep{false, 0x60C2, 3, 1, 0};     // no sub 3
  steps.steps[steps.count++] = SdoStep{false, 0x6007, 0, 2, 4};     // above HighLimit 3
  steps.steps[steps.count++] = SdoStep{false, 0x6060, 0, 1, 0xFB};  // -5 below LowLimit -4
  steps.steps[steps.count++] = SdoStep{false, 0x6060, 0, 1, 0xFC};  // -4: fine
  steps.steps[steps.count++] = SdoStep{true, 0x1008, 0, 4, 0};      // VISIBLE_STRING read as 4

  const std::vector<std::string> sut = validate_writes(eds.file, steps);

  const std::string at6066 = kEds + ":" + std::to_string(eds.file.find(0x6066, 0)->line);
  const std::string at6041 = kEds + ":" + std::to_string(eds.file.find(0x6041, 0)->line);
  const std::string at6007 = kEds + ":" + std::to_string(eds.file.find(0x6007, 0)->line);
  const std::string at6060 = kEds + ":" + std::to_string(eds.file.find(0x6060, 0)->line);
  const std::string at1008 = kEds + ":" + std::to_string(eds.file.find(0x1008, 0)->line);
  EXPECT_EQ(joined(sut),
            "node 3: write 0x6066:0 = 10 (Following error time out): 4 bytes, but " + at6066 +
                " declares UNSIGNED16 (2 bytes)\n"
                "node 3: write 0x6041:0 = 0 (Statusword): " +
                at6041 +
                " declares it ro, not writable\n"
                "node 3: write 0x60C2:3 = 0: object 0x60C2 has no sub-index 3 in " +
                kEds +
                "\n"
                "node 3: write 0x6007:0 = 4 (Abort connection option code): above HighLimit 3 (" +
                at6007 +
                ")\n"
                "node 3: write 0x6060:0 = 251 (Modes of operation): below LowLimit -4 (" +
                at6060 +
                ")\n"
                "node 3: read 0x1008:0 (Manufacturer device name): 4 bytes, but " +
                at1008 + " declares VISIBLE_STRING (variable length)\n");
}

TEST(EdsValidate, ReadOfWriteOnlyIsReported) {
  const OdLoad eds = parse_object_dictionary(
      listed(std::string("[2000]\nParameterName=Command\nDataType=7\nAccessType=wo\n") + kVar2001),
      "t.eds", 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);
  SdoSteps steps;
  steps.steps[steps.count++] = SdoStep{true, 0x2000, 0, 4, 0};
  steps.steps[steps.count++] = SdoStep{false, 0x2000, 0, 4, 1};

  EXPECT_EQ(joined(validate_writes(eds.file, steps)),
            "node 3: read 0x2000:0 (Command): t.eds:5 declares it wo, not readable\n");
}

// --- the DCF's parameter writes

TEST(EdsParameterWrites, InFileOrderWithoutWhatTheMasterOwns) {
  const OdLoad dcf = load_object_dictionary(kDcf, 3);
  ASSERT_TRUE(dcf.ok()) << joined(dcf.errors);
  const MasterConfig c = master_config();

  const ParameterWrites sut = parameter_writes(dcf.file, build_steps(c.drives[0], c));

  ASSERT_EQ(sut.steps.size(), 4U);
  const auto expect_write = [](const SdoStep& s, std::uint16_t index, std::uint8_t size,
                               std::uint32_t value) {
    EXPECT_FALSE(s.read);
    EXPECT_EQ(s.index, index);
    EXPECT_EQ(s.subindex, 0);
    EXPECT_EQ(s.size, size);
    EXPECT_EQ(s.value, value) << std::hex << index;
  };
  expect_write(sut.steps[0], 0x2001, 2, 0xFF38);  // -200, INTEGER16
  expect_write(sut.steps[1], 0x1014, 4, 0x83);    // $NODEID+0x80
  expect_write(sut.steps[2], 0x6081, 4, 100000);
  expect_write(sut.steps[3], 0x2003, 1, 15);  // 017 octal
  EXPECT_EQ(
      joined(sut.conflicts),
      kDcf +
          ":71: node 3 0x1401:1 (COB-ID used by RPDO) ParameterValue $NODEID+0x300: the master "
          "owns the PDO configuration (0x1400-0x1BFF) and leaves this one at its default "
          "$NODEID+0x80000300; not taken\n" +
          kDcf +
          ":100: node 3 0x1017:0 (Producer heartbeat time) ParameterValue 100: the master "
          "writes 50 from its configuration; not taken\n" +
          kDcf +
          ":137: node 3 0x6040:0 (Controlword) ParameterValue 0x000F: the master sends "
          "this object cyclically (RPDO1); not written\n" +
          kDcf +
          ":163: node 3 0x1010:1 (Save all parameters) ParameterValue 0x65766173: "
          "store/restore parameters is a command, not a parameter; not written\n" +
          kDcf +
          ":194: node 3 0x6007:0 (Abort connection option code) ParameterValue 3: the "
          "master writes 1 from its configuration; not taken\n");
  EXPECT_EQ(joined(sut.errors),
            kDcf +
                ":144: node 3 0x2002:0 (Axis label) ParameterValue axis three: VISIBLE_STRING "
                "(variable length) cannot be written by an expedited SDO download (at most 4 "
                "bytes)\n");
  EXPECT_FALSE(sut.ok());
}

TEST(EdsParameterWrites, LongerThanFourBytesIsRefused) {
  const OdLoad dcf = parse_object_dictionary(
      "[DeviceComissioning]\nNodeID=3\n" +
          listed("[2000]\nDataType=0x001B\nAccessType=rw\nParameterValue=1\n"
                 "[2001]\nDataType=0x0007\nAccessType=rw\nParameterValue=2\n"),
      "t.dcf", 3);
  ASSERT_TRUE(dcf.ok()) << joined(dcf.errors);

  const ParameterWrites sut = parameter_writes(dcf.file, SdoSteps{});

  EXPECT_EQ(
      joined(sut.errors),
      "t.dcf:10: node 3 0x2000:0 ParameterValue 1: UNSIGNED64 (8 bytes) cannot be written by an "
      "expedited SDO download (at most 4 bytes)\n");
  ASSERT_EQ(sut.steps.size(), 1U);
  EXPECT_EQ(sut.steps[0].index, 0x2001);
  EXPECT_EQ(sut.steps[0].value, 2U);
}

TEST(EdsParameterWrites, AnEdsWithoutParameterValuesGivesNone) {
  const OdLoad eds = load_object_dictionary(kEds, 3);
  ASSERT_TRUE(eds.ok()) << joined(eds.errors);

  const ParameterWrites sut = parameter_writes(eds.file, SdoSteps{});

  EXPECT_TRUE(sut.ok());
  EXPECT_TRUE(sut.steps.empty());
}

}  // namespace

// The DDS Security files checked before the drives (issue 25): tools/dds-certs makes a good
// cell and a second one (another CA); each bad kind of file is made from them and must be
// refused by check_security_files and by `tau-controller --check` (exit 1) with a message that
// names the file and what is wrong. A real start with bad files stops before the CAN side.
#include <gtest/gtest.h>
#include <openssl/bn.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "tau/dds/dds.hpp"
#include "tau/dds/security_check.hpp"

#ifndef TAU_DDS_CERTS
#error "TAU_DDS_CERTS must name tools/dds-certs"
#endif
#ifndef TAU_CONTROLLER_BIN
#error "TAU_CONTROLLER_BIN must name the tau-controller binary"
#endif

namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

void run_or_throw(const std::string& cmd) {
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("failed: " + cmd);
}

// Runs tau-controller with `args`; returns its exit status and its stderr.
std::pair<int, std::string> controller(const std::string& args, const fs::path& scratch) {
  const fs::path err = scratch / "stderr.txt";
  const std::string cmd = "timeout 60 " + std::string(TAU_CONTROLLER_BIN) + " " + args + " 2>" +
                          err.string() + " >/dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read(err)};
}

class SecurityCheck : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("tau-seccheck-" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    good_ = root_ / "good";
    other_ = root_ / "other";
    run_or_throw(std::string(TAU_DDS_CERTS) + " " + good_.string() + " >/dev/null");
    run_or_throw(std::string(TAU_DDS_CERTS) + " " + other_.string() + " >/dev/null");
    sut_ = root_ / "sut";
    fs::copy(good_, sut_);
    config_ = root_ / "controller.toml";
    // A CAN interface that does not exist: a start that gets past DDS fails there, visibly.
    write(config_, "[can]\ninterface = \"taunone0\"\n[dds]\nsecurity = true\nsecurity_dir = \"" +
                       sut_.string() + "\"\n");
  }
  void TearDown() override { fs::remove_all(root_); }

  tau::dds::SecurityConfig security() const {
    tau::dds::SecurityConfig s;
    s.enabled = true;
    s.dir = sut_.string();
    s.identity = "controller";
    return s;
  }
  // Both checks refuse, naming `file` and saying `what`.
  void expect_refused(const std::string& file, const std::string& what) {
    const std::string path = (sut_ / file).string();
    try {
      tau::dds::check_security_files(security());
      ADD_FAILURE() << "accepted a bad " << file;
    } catch (const tau::dds::DdsError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("security: " + path + ": "), std::string::npos) << m;
      EXPECT_NE(m.find(what), std::string::npos) << m;
    }
    const auto [rc, err] = controller("-c " + config_.string() + " --check", root_);
    EXPECT_EQ(rc, 1) << err;
    EXPECT_NE(err.find(path), std::string::npos) << err;
    EXPECT_NE(err.find(what), std::string::npos) << err;
    EXPECT_EQ(err.find("configuration OK"), std::string::npos) << err;
  }

  fs::path root_, good_, other_, sut_, config_;
};

TEST_F(SecurityCheck, FilesOfOneDdsCertsRunPass) {
  EXPECT_NO_THROW(tau::dds::check_security_files(security()));
  const auto [rc, err] = controller("-c " + config_.string() + " --check", root_);
  EXPECT_EQ(rc, 0) << err;
  EXPECT_NE(err.find("configuration OK"), std::string::npos) << err;
}

TEST_F(SecurityCheck, ACertificateOfAnotherCaIsRefused) {
  fs::copy_file(other_ / "controller.pem", sut_ / "controller.pem",
                fs::copy_options::overwrite_existing);
  expect_refused("controller.pem", "not issued by the CA");
}

// An expired identity certificate, signed by the cell's own CA (dds-certs makes only valid
// ones: this one is made here, with OpenSSL, from the same key and subject).
TEST_F(SecurityCheck, AnExpiredCertificateIsRefused) {
  const auto load_key = [](const fs::path& p) {
    FILE* f = std::fopen(p.c_str(), "r");
    EVP_PKEY* k = PEM_read_PrivateKey(f, nullptr, nullptr, nullptr);
    std::fclose(f);
    return k;
  };
  const auto load_cert = [](const fs::path& p) {
    FILE* f = std::fopen(p.c_str(), "r");
    X509* c = PEM_read_X509(f, nullptr, nullptr, nullptr);
    std::fclose(f);
    return c;
  };
  EVP_PKEY* ca_key = load_key(good_ / "ca.key");
  EVP_PKEY* key = load_key(good_ / "controller.key");
  X509* ca = load_cert(good_ / "ca.pem");
  X509* old = load_cert(good_ / "controller.pem");
  ASSERT_TRUE(ca_key && key && ca && old);
  X509* cert = X509_new();
  X509_set_version(cert, 2);
  ASN1_INTEGER_set(X509_get_serialNumber(cert), 4242);
  X509_set_issuer_name(cert, X509_get_subject_name(ca));
  X509_set_subject_name(cert, X509_get_subject_name(old));
  X509_set_pubkey(cert, key);
  X509_gmtime_adj(X509_getm_notBefore(cert), -10L * 86400);
  X509_gmtime_adj(X509_getm_notAfter(cert), -1L * 86400);
  ASSERT_GT(X509_sign(cert, ca_key, EVP_sha256()), 0);
  FILE* out = std::fopen((sut_ / "controller.pem").c_str(), "w");
  ASSERT_NE(out, nullptr);
  PEM_write_X509(out, cert);
  std::fclose(out);
  X509_free(cert);
  X509_free(old);
  X509_free(ca);
  EVP_PKEY_free(key);
  EVP_PKEY_free(ca_key);
  expect_refused("controller.pem", "expired on");
}

TEST_F(SecurityCheck, PermissionsSignedByAnotherCaAreRefused) {
  fs::copy_file(other_ / "controller.permissions.p7s", sut_ / "controller.permissions.p7s",
                fs::copy_options::overwrite_existing);
  expect_refused("controller.permissions.p7s", "signature does not verify");
}

TEST_F(SecurityCheck, TamperedPermissionsAreRefused) {
  std::string p7s = read(sut_ / "controller.permissions.p7s");
  const std::size_t at = p7s.find("/command<");
  ASSERT_NE(at, std::string::npos);
  p7s.replace(at, 9, "/commanx<");  // a topic renamed after signing
  write(sut_ / "controller.permissions.p7s", p7s);
  expect_refused("controller.permissions.p7s", "signature does not verify");
}

TEST_F(SecurityCheck, GovernanceSignedByAnotherCaIsRefused) {
  fs::copy_file(other_ / "governance.p7s", sut_ / "governance.p7s",
                fs::copy_options::overwrite_existing);
  expect_refused("governance.p7s", "signature does not verify");
}

TEST_F(SecurityCheck, PermissionsOfAnotherIdentityAreRefused) {
  fs::copy_file(good_ / "cell.permissions.p7s", sut_ / "controller.permissions.p7s",
                fs::copy_options::overwrite_existing);
  expect_refused("controller.permissions.p7s", "not the subject of");
}

TEST_F(SecurityCheck, AKeyThatIsNotTheCertificatesIsRefused) {
  fs::copy_file(good_ / "cell.key", sut_ / "controller.key", fs::copy_options::overwrite_existing);
  expect_refused("controller.key", "is not the key of");
}

// Permissions whose validity ended, signed by the cell's own CA (as dds-certs signs).
TEST_F(SecurityCheck, ExpiredPermissionsAreRefused) {
  std::string xml = read(good_ / "controller.permissions.xml");
  const std::size_t a = xml.find("<not_after>");
  const std::size_t b = xml.find("</not_after>");
  ASSERT_TRUE(a != std::string::npos && b != std::string::npos);
  xml.replace(a + 11, b - a - 11, "2020-01-01T00:00:00");
  write(root_ / "expired.xml", xml);
  run_or_throw("openssl smime -sign -text -in " + (root_ / "expired.xml").string() + " -out " +
               (sut_ / "controller.permissions.p7s").string() + " -signer " +
               (good_ / "ca.pem").string() + " -inkey " + (good_ / "ca.key").string());
  expect_refused("controller.permissions.p7s", "expired on 2020-01-01T00:00:00");
}

// The real start: bad files stop it before the CAN side (the interface does not exist, so a
// start that got there would say so); good files make the DDS participant first, then fail
// at the interface.
TEST_F(SecurityCheck, TheStartRefusesBadFilesBeforeTheCanSideAndMakesTheParticipantFirst) {
  {
    const auto [rc, err] = controller("-c " + config_.string(), root_);
    EXPECT_EQ(rc, 1) << err;
    const std::size_t dds = err.find("DDS participant up");
    const std::size_t can = err.find("CAN interface 'taunone0'");
    ASSERT_NE(dds, std::string::npos) << err;
    ASSERT_NE(can, std::string::npos) << err;
    EXPECT_LT(dds, can) << err;
  }
  fs::copy_file(other_ / "controller.permissions.p7s", sut_ / "controller.permissions.p7s",
                fs::copy_options::overwrite_existing);
  const auto [rc, err] = controller("-c " + config_.string(), root_);
  EXPECT_EQ(rc, 1) << err;
  EXPECT_NE(err.find("controller.permissions.p7s"), std::string::npos) << err;
  EXPECT_EQ(err.find("taunone0'"), std::string::npos) << "reached the CAN side: " << err;
  // What only the plugins refuse (permissions of another domain) also stops it before CAN.
  fs::copy_file(good_ / "controller.permissions.p7s", sut_ / "controller.permissions.p7s",
                fs::copy_options::overwrite_existing);
  write(config_, read(config_) + "domain = 3\n");
  const auto [rc2, err2] = controller("-c " + config_.string(), root_);
  EXPECT_EQ(rc2, 1) << err2;
  EXPECT_EQ(err2.find("taunone0'"), std::string::npos) << "reached the CAN side: " << err2;
}

}  // namespace

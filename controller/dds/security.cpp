// DDS Security: the files a participant loads, their checks before it is made, and the QoS
// properties that load Cyclone's plugins with them.
#include <dds/dds.h>
#include <dds/security/dds_security_api_defs.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>

#include "tau/dds/entities.hpp"
#include "tau/dds/dds.hpp"
#include "tau/dds/security_check.hpp"

#ifndef TAU_DDS_SECURITY_PLUGIN_DIR
#error "TAU_DDS_SECURITY_PLUGIN_DIR must name the directory of libdds_security_auth.so"
#endif

namespace tau::dds {
namespace {

// Identities name files: no path separators, no leading dot.
bool valid_identity(const std::string& name) {
  if (name.empty() || name.size() > 64 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '_' || ch == '-' || ch == '.';
  });
}

}  // namespace

// The participant QoS that loads the security plugins with `files`: the "dds.sec.*"
// properties of DDS Security 1.1 as Cyclone 0.10 reads them (dds_security_api_defs.h).
dds_qos_t* security_qos(const SecurityFiles& f) {
  dds_qos_t* q = dds_create_qos();
  const auto uri = [](const std::string& path) { return "file:" + path; };
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_PATH, f.auth_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_INIT, "init_authentication");
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_FINALIZE, "finalize_authentication");
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_PATH, f.access_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_INIT, "init_access_control");
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_FINALIZE, "finalize_access_control");
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_PATH, f.crypto_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_INIT, "init_crypto");
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_FINALIZE, "finalize_crypto");
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_IDENTITY_CA, uri(f.identity_ca).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_IDENTITY_CERT, uri(f.identity_certificate).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_PRIV_KEY, uri(f.private_key).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_PERMISSIONS_CA, uri(f.permissions_ca).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_GOVERNANCE, uri(f.governance).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_PERMISSIONS, uri(f.permissions).c_str());
  return q;
}


SecurityFiles security_files(const SecurityConfig& security) {
  if (!valid_identity(security.identity)) {
    throw DdsError("security identity must be a file name (letters, digits, '_', '-', '.'), not '" +
                   security.identity + "'");
  }
  if (security.dir.empty()) throw DdsError("security directory must not be empty");
  const std::string dir = std::filesystem::absolute(security.dir).lexically_normal().string();
  const std::string id = dir + "/" + security.identity;
  const std::string plugins = TAU_DDS_SECURITY_PLUGIN_DIR;
  return SecurityFiles{dir + "/ca.pem",
                       id + ".pem",
                       id + ".key",
                       dir + "/ca.pem",
                       dir + "/governance.p7s",
                       id + ".permissions.p7s",
                       plugins + "/libdds_security_auth.so",
                       plugins + "/libdds_security_ac.so",
                       plugins + "/libdds_security_crypto.so"};
}

void check_security_files(const SecurityConfig& security) {
  if (!security.enabled) return;
  const SecurityFiles f = security_files(security);
  for (const std::string* plugin : {&f.auth_plugin, &f.access_plugin, &f.crypto_plugin}) {
    if (!std::filesystem::is_regular_file(*plugin)) {
      throw DdsError(
          "security: " + *plugin +
          " is missing (Cyclone DDS's security plugins: apt-get install libddsc0debian)");
    }
  }
  for (const std::string* file :
       {&f.identity_ca, &f.governance, &f.identity_certificate, &f.private_key, &f.permissions}) {
    std::error_code ec;
    const bool regular = std::filesystem::is_regular_file(*file, ec);
    if (!regular || !std::ifstream(*file).good()) {
      throw DdsError("security: " + *file + (regular ? " cannot be read" : " is missing") +
                     " (tools/dds-certs makes it; identity '" + security.identity + "' in " +
                     security.dir + ")");
    }
  }
  // What the plugins will check at the participant's creation, checked now with a message
  // that names the file (Cyclone only logs a reason and fails).
  verify_security_files(f, static_cast<std::int64_t>(std::time(nullptr)));
}

}  // namespace tau::dds

#pragma once
// The DDS Security files verified as the participant's plugins will verify them (OpenSSL),
// so that `tau-controller --check` and the start refuse bad files with a message naming the
// file, before any drive is touched.
#include <cstdint>

#include "tau/dds/dds.hpp"

namespace tau::dds {

/// Throws DdsError ("security: FILE: what is wrong") unless: the identity certificate chains
/// to the identity CA and is valid at `now_s` (seconds since the epoch), the CA too; the
/// private key is the certificate's; governance and permissions are S/MIME signed by the
/// permissions CA; the permissions are valid at `now_s` and their subject_name is the
/// certificate's subject. The files must exist (check_security_files checks that first).
void verify_security_files(const SecurityFiles& files, std::int64_t now_s);

}  // namespace tau::dds

#pragma once
// The fake drive's EDS (CiA 306), written from its object dictionary: the one definition of its
// objects is Drive::build_od() (names, kinds, types, access, PDO mapping, defaults), and
// tools/tau-fake-drive generates tau-fake-drive.eds from it at build time.
#include <ostream>

#include "tau/fake/drive.hpp"

namespace tau::fake {

/// Writes the EDS of `drive` as constructed (its defaults are those at power-on; defaults that
/// depend on the node-ID are written as $NODEID+offset). The text depends on nothing but the
/// drive: no dates or times of the build.
void write_eds(std::ostream& out, const Drive& drive);

}  // namespace tau::fake

// tau-fake-drive-eds OUTPUT: writes the fake drive's EDS (CiA 306) from its object dictionary.
// Run by the build (tools/tau-fake-drive/CMakeLists.txt); the file is installed with
// tau-fake-drive to share/tau/eds/.
#include <cstdio>
#include <exception>
#include <fstream>

#include "tau/fake/drive.hpp"
#include "tau/fake/eds_writer.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: tau-fake-drive-eds OUTPUT\n");
    return 2;
  }
  try {
    const tau::fake::Drive drive{
        tau::fake::DriveSpec{}};  // the defaults tau-fake-drive starts with
    std::ofstream out(argv[1], std::ios::binary | std::ios::trunc);
    tau::fake::write_eds(out, drive);
    out.close();
    if (!out) {
      std::fprintf(stderr, "tau-fake-drive-eds: cannot write %s\n", argv[1]);
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tau-fake-drive-eds: %s\n", e.what());
    return 1;
  }
}

// The `sawcal` executable: a thin wrapper around sawcal::RunCli.
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"

int main(int argc, char** argv) {
  std::vector<std::string> args;
  for (int i = 1; i < argc; ++i) {
    args.emplace_back(argv[i]);
  }
  sawcal::InstallTempFileCleanup();
  try {
    return sawcal::RunCli(args, std::cout, std::cerr);
  } catch (const std::exception& e) {
    // Only allocation failure or a library bug can reach here.
    std::cerr << "sawcal: internal error: " << e.what() << "\n";
    return 1;
  }
}

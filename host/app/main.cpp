// `selftouch` — one binary, many subcommands (selftouch help).
#include <cstdio>
#include <cstring>
#include <exception>

#include "selftouch/app/cli.hpp"
#include "selftouch/host/error.hpp"

namespace {
void usage() {
  std::printf("usage: selftouch <command> [options]\n\ncommands:\n");
  for (const auto& c : selftouch::app::commands()) std::printf("  %-12s %s\n", c.name, c.summary);
  std::printf("\n`selftouch <command> --help` describes a command.\n");
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "help") == 0 || std::strcmp(argv[1], "--help") == 0) {
    usage();
    return argc < 2 ? 2 : 0;
  }
  for (const auto& c : selftouch::app::commands()) {
    if (std::strcmp(c.name, argv[1]) == 0) {
      try {
        return c.run(argc - 1, argv + 1);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "selftouch %s: error: %s\n", c.name, e.what());
        return 1;
      }
    }
  }
  std::fprintf(stderr, "selftouch: unknown command '%s'\n\n", argv[1]);
  usage();
  return 2;
}

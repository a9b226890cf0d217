// `hardline`: the render server's command-line entry point.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "commands.h"

namespace {
const char* kUsage =
    "hardline: a CPU ray-tracing render server that never misses a frame deadline\n"
    "\n"
    "usage: hardline <command> [options]\n"
    "\n"
    "commands:\n"
    "  render   render one frame of a scene to an image file (see hardline render --help)\n"
    "  lines    draw a scene's visible feature lines to SVG or PNG (see hardline lines --help)\n"
    "  serve    run the render service: HTTP + WebSocket (see hardline serve --help)\n"
    "\n"
    "Scenes are files (.gltf .glb .ply .obj .off .stl .vdb) or builtin:default.\n";
}

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  if (command == "render") return hardline::render_command(argc - 1, argv + 1);
  if (command == "lines") return hardline::lines_command(argc - 1, argv + 1);
  if (command == "serve") return hardline::serve_command(argc - 1, argv + 1);
  std::fprintf(stderr, "hardline: unknown command '%s'\n\n%s", command.c_str(), kUsage);
  return 2;
}

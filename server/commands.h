#pragma once
// Subcommands of the `hardline` binary. Each returns the process exit code.
namespace hardline {
int render_command(int argc, char** argv);  // argv[0] is "render"
int lines_command(int argc, char** argv);   // argv[0] is "lines"
int serve_command(int argc, char** argv);   // argv[0] is "serve"
}

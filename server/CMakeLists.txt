# The `hardline` command: render / lines now, serve later (issue 6).
add_executable(hardline main.cpp render_command.cpp lines_command.cpp cli_args.cpp)
target_link_libraries(hardline PRIVATE hardline_kernels nlohmann_json::nlohmann_json)

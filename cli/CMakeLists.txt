# hardline_cli: the one command-line parser of hardline, hardline-client and hardline-bench
# (CLI11, libcli11-dev); no engine, no network.
add_library(hardline_cli STATIC args.cpp)
target_include_directories(hardline_cli PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(hardline_cli PRIVATE CLI11::CLI11)

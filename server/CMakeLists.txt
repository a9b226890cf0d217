# The `hardline` command: render / lines now, serve later (issue 6).
find_package(Boost 1.74 CONFIG REQUIRED)
add_executable(hardline main.cpp render_command.cpp lines_command.cpp cli_args.cpp
  serve_command.cpp frame_renderer.cpp scene_registry.cpp metrics.cpp auth.cpp session.cpp
  http_server.cpp)
target_link_libraries(hardline PRIVATE hardline_kernels hardline_protocol nlohmann_json::nlohmann_json
                                       Boost::headers Threads::Threads)

# Integration tests: the real `hardline serve` on an ephemeral loopback port, driven by the
# client library (tests/server).
add_executable(hardline-server-tests ${CMAKE_SOURCE_DIR}/tests/server/server_test.cpp)
target_link_libraries(hardline-server-tests PRIVATE hardline_client_net hardline_protocol GTest::gtest_main
                                                    nlohmann_json::nlohmann_json)
target_compile_definitions(hardline-server-tests PRIVATE HARDLINE_CLI="$<TARGET_FILE:hardline>")
add_dependencies(hardline-server-tests hardline)
include(GoogleTest)
gtest_discover_tests(hardline-server-tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# The `hardline` command (render, lines, serve) and the server integration tests.
find_package(Boost 1.74 CONFIG REQUIRED)

# The browser viewer (client/web) is compiled in: each file becomes a byte array in a generated
# source, so `hardline serve` needs no data directory at run time. Editing a file re-runs CMake.
file(GLOB HARDLINE_WEB_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/client/web/*)
list(SORT HARDLINE_WEB_FILES)
set(HARDLINE_WEB_ARRAYS "")
set(HARDLINE_WEB_TABLE "")
set(web_index 0)
foreach(web_file IN LISTS HARDLINE_WEB_FILES)
  if(IS_DIRECTORY ${web_file})
    continue()
  endif()
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${web_file})
  get_filename_component(web_name ${web_file} NAME)
  file(READ ${web_file} web_hex HEX)
  string(LENGTH "${web_hex}" web_hex_len)
  math(EXPR web_size "${web_hex_len} / 2")
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," web_bytes "${web_hex}")
  string(APPEND HARDLINE_WEB_ARRAYS "const unsigned char kWeb${web_index}[] = {${web_bytes}0x00};\n")
  string(APPEND HARDLINE_WEB_TABLE "    {\"${web_name}\", kWeb${web_index}, ${web_size}},\n")
  math(EXPR web_index "${web_index} + 1")
endforeach()
configure_file(static_files_data.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/static_files_data.cpp @ONLY)

add_executable(hardline main.cpp render_command.cpp lines_command.cpp cli_args.cpp
  serve_command.cpp frame_renderer.cpp scene_registry.cpp metrics.cpp auth.cpp origin_policy.cpp client_limits.cpp session.cpp
  http_server.cpp job_pool.cpp request_target.cpp service_error.cpp static_files.cpp ${CMAKE_CURRENT_BINARY_DIR}/static_files_data.cpp)
target_link_libraries(hardline PRIVATE hardline_kernels hardline_protocol hardline_cli nlohmann_json::nlohmann_json
                                       Boost::headers Threads::Threads)

# Reads .vdb files for hardline in a process of its own (kernels/scene/volume_reader.h); built
# beside it, where hardline looks for it.
add_executable(hardline-vdb-reader vdb_reader_main.cpp)
target_link_libraries(hardline-vdb-reader PRIVATE hardline_kernels)
add_dependencies(hardline hardline-vdb-reader)

# Integration tests: the real `hardline serve` on an ephemeral loopback port, driven by the
# client library (tests/server).
add_executable(hardline-server-tests ${CMAKE_SOURCE_DIR}/tests/server/server_test.cpp)
target_link_libraries(hardline-server-tests PRIVATE hardline_client_net hardline_protocol GTest::gtest_main
                                                    nlohmann_json::nlohmann_json)
get_filename_component(HARDLINE_SHARED_DATA ${CMAKE_SOURCE_DIR}/../shared/data ABSOLUTE)
target_compile_definitions(hardline-server-tests PRIVATE HARDLINE_CLI="$<TARGET_FILE:hardline>"
                                                         HARDLINE_SHARED_DATA="${HARDLINE_SHARED_DATA}")
add_dependencies(hardline-server-tests hardline)
include(GoogleTest)
gtest_discover_tests(hardline-server-tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

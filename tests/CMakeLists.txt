# One GoogleTest binary for the engine's unit tests: fewer links keep the 2-core build short.
set(HARDLINE_UNIT_TEST_GLOB "*_test.cpp" CACHE STRING "Which unit-test files to build (for partial builds)")
file(GLOB HARDLINE_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/${HARDLINE_UNIT_TEST_GLOB})
# server/client_limits.cpp is plain C++ with no Beast: its unit test builds it here.
add_executable(hardline-tests ${HARDLINE_UNIT_TESTS} unit/test_support.cpp unit/trace_scenes.cpp unit/analytic_meshes.cpp
                              ${CMAKE_SOURCE_DIR}/server/client_limits.cpp ${CMAKE_SOURCE_DIR}/server/service_error.cpp
                              ${CMAKE_SOURCE_DIR}/server/request_target.cpp)
target_include_directories(hardline-tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit ${CMAKE_SOURCE_DIR}/server)
target_link_libraries(hardline-tests PRIVATE hardline_kernels hardline_protocol GTest::gtest_main GTest::gmock nlohmann_json::nlohmann_json)
# volume_limits_test writes hostile .vdb files with OpenVDB itself.
target_link_libraries(hardline-tests PRIVATE OpenVDB::openvdb)
# Tests that use ../shared/data skip with a message when it is absent.
get_filename_component(HARDLINE_SHARED_DATA ${CMAKE_SOURCE_DIR}/../shared/data ABSOLUTE)
target_compile_definitions(hardline-tests PRIVATE HARDLINE_SHARED_DATA="${HARDLINE_SHARED_DATA}"
                                                  HARDLINE_CLI="$<TARGET_FILE:hardline>"
                                                  HARDLINE_VDB_READER="$<TARGET_FILE:hardline-vdb-reader>"
                                                  HARDLINE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
include(GoogleTest)
# Labels: unit here, web below; the server tests (server/CMakeLists.txt) have none. The
# sanitizer runs (scripts/test.sh --sanitize) take all but web.
gtest_discover_tests(hardline-tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS unit)
add_dependencies(hardline-tests hardline)

# The browser viewer (client/web): its protocol module against the golden vectors (node's own
# test runner), and end to end in Debian's chromium through playwright-core (tests/web; run
# `npm ci --prefix tests/web` first, as scripts/test.sh does; skipped without it).
find_program(HARDLINE_NODE node)
if(HARDLINE_NODE)
  add_test(NAME web.protocol COMMAND ${HARDLINE_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/web/protocol.test.mjs)
  set_tests_properties(web.protocol PROPERTIES TIMEOUT 60 LABELS web)
  add_test(NAME web.viewer_e2e COMMAND ${HARDLINE_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/web/viewer.e2e.mjs $<TARGET_FILE:hardline>)
  # Alone, so the pacing it checks is not disturbed by other tests on the same cores.
  set_tests_properties(web.viewer_e2e PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE LABELS web)
else()
  message(STATUS "node not found: the web viewer tests are not registered")
endif()

# docker/nginx/hardline.conf in front of the real server, over TLS (skipped without nginx).
add_test(NAME proxy.nginx_tls
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/proxy/proxy_test.sh $<TARGET_FILE:hardline>
                 ${CMAKE_SOURCE_DIR}/docker/nginx/hardline.conf ${CMAKE_CURRENT_SOURCE_DIR}/proxy/ws_through_tls.py)
set_tests_properties(proxy.nginx_tls PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 LABELS proxy)

# libFuzzer targets (tests/fuzz; scripts/fuzz.sh), only in a -DHARDLINE_FUZZ=ON clang build.
if(HARDLINE_FUZZ)
  add_subdirectory(fuzz)
endif()

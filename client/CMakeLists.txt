# client/: the CLI client and load-test harness (hardline-client); depends on
# hardline_protocol and Boost (Beast), never on kernels (docs/design.md "Layout").
find_package(Boost 1.74 CONFIG REQUIRED)
# The Beast client code, shared with the server tests (server/CMakeLists.txt).
add_library(hardline_client_net STATIC net.cpp abuse.cpp)
target_include_directories(hardline_client_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hardline_client_net PUBLIC hardline_protocol Boost::headers Threads::Threads
                                          nlohmann_json::nlohmann_json)
add_executable(hardline-client main.cpp)
target_link_libraries(hardline-client PRIVATE hardline_client_net hardline_protocol hardline_cli nlohmann_json::nlohmann_json)

# hardline_protocol: the wire format (PROTOCOL.md). Depends on nlohmann_json only, never on
# kernels, so the clients can link it without the engine (docs/design.md "Layout").
add_library(hardline_protocol STATIC src/errors.cpp src/frame.cpp src/messages.cpp)
target_include_directories(hardline_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(hardline_protocol PUBLIC nlohmann_json::nlohmann_json)
# The golden vectors (protocol/vectors) for the tests that read them.
target_compile_definitions(hardline_protocol INTERFACE
  HARDLINE_PROTOCOL_VECTORS="${CMAKE_CURRENT_SOURCE_DIR}/vectors")

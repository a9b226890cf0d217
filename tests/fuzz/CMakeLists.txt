# libFuzzer targets (docs/design.md "Trust boundaries"; scripts/fuzz.sh runs them). Configured
# only with -DHARDLINE_FUZZ=ON under clang, where the top-level CMakeLists.txt instruments
# every target with coverage, ASan and UBSan.
#
# The loaders get a library of their own rather than hardline_kernels: the fuzzers reach
# scene loading and the transfer-function parser only, and an instrumented build of the
# whole engine (Embree scenes, features, tracing, scheduling) would take several times as
# long on two cores for code no fuzzer calls. A source missing here fails the link.
set(_k ${PROJECT_SOURCE_DIR}/kernels)
add_library(hardline_fuzz_loaders STATIC
  ${_k}/scene/scene_data.cpp
  ${_k}/scene/validate.cpp
  ${_k}/scene/load_scene.cpp
  ${_k}/scene/gltf_loader.cpp
  ${_k}/scene/openmesh_loader.cpp
  ${_k}/scene/builtin_scenes.cpp
  ${_k}/scene/volume.cpp
  ${_k}/scene/volume_reader.cpp
  ${_k}/trace/transfer_function.cpp
)
target_include_directories(hardline_fuzz_loaders PUBLIC ${_k})
target_link_libraries(hardline_fuzz_loaders
  PUBLIC glm::glm TBB::tbb
  PRIVATE OpenMeshCore OpenMeshTools TinyGLTF::TinyGLTF OpenVDB::openvdb nlohmann_json::nlohmann_json
          Threads::Threads)
# gltf_loader.cpp reads stb_image.h where the top level found stb (as hardline_kernels).
if(TARGET PkgConfig::STB)
  target_link_libraries(hardline_fuzz_loaders PRIVATE PkgConfig::STB)
endif()

add_custom_target(hardline-fuzz)
# hardline_fuzz(NAME SOURCE [DEFINES...] [LIBS...]): bin/fuzz_NAME.
function(hardline_fuzz name source)
  cmake_parse_arguments(F "" "" "DEFINES;LIBS" ${ARGN})
  add_executable(fuzz_${name} ${source})
  target_compile_definitions(fuzz_${name} PRIVATE ${F_DEFINES})
  target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(hardline-fuzz fuzz_${name})
endfunction()

hardline_fuzz(client_message client_message_fuzz.cpp LIBS hardline_protocol)
hardline_fuzz(server_message server_message_fuzz.cpp LIBS hardline_protocol)
hardline_fuzz(frame_header frame_header_fuzz.cpp LIBS hardline_protocol)
hardline_fuzz(transfer_function transfer_function_fuzz.cpp LIBS hardline_protocol hardline_fuzz_loaders)
foreach(ext ply obj off stl glb gltf)
  hardline_fuzz(${ext} scene_file_fuzz.cpp DEFINES HARDLINE_FUZZ_EXT=".${ext}" LIBS hardline_fuzz_loaders)
endforeach()
hardline_fuzz(vdb vdb_fuzz.cpp LIBS hardline_fuzz_loaders)

# Writes the tiny .vdb seeds (tests/fuzz/make_corpus.py runs it); not a fuzzer.
add_executable(fuzz_make_vdb_seeds make_vdb_seeds.cpp)
target_link_libraries(fuzz_make_vdb_seeds PRIVATE OpenVDB::openvdb TBB::tbb)

# hardline-bench: timing programs that print one JSON object each (never pass/fail).
add_executable(hardline-bench main.cpp trace_bench.cpp lines_bench.cpp reconstruct_bench.cpp featurebuf_bench.cpp deadline_bench.cpp reuse_bench.cpp)
target_link_libraries(hardline-bench PRIVATE hardline_kernels hardline_protocol hardline_cli nlohmann_json::nlohmann_json)

# Feature lines (issue 3): sources added to the engine library.
target_sources(hardline_kernels PRIVATE
)

# Checkpoint schema (compiled by flatc at build time), reader + verifier, writer.
add_library(dia_checkpoint INTERFACE)
target_include_directories(dia_checkpoint INTERFACE ${PROJECT_SOURCE_DIR})

# Checkpoint schema (compiled by flatc at build time), reader + verifier, writer.
# The runtime uses FlatBuffers header-only (no libflatbuffers link), so a controller build
# stays lean.
set(DIA_GENERATED_DIR ${CMAKE_BINARY_DIR}/generated)
set(DIA_CHECKPOINT_FBS ${CMAKE_CURRENT_SOURCE_DIR}/dia_checkpoint.fbs)
set(DIA_CHECKPOINT_GENERATED ${DIA_GENERATED_DIR}/dia_checkpoint_generated.h)
add_custom_command(
  OUTPUT ${DIA_CHECKPOINT_GENERATED}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${DIA_GENERATED_DIR}
  COMMAND ${FLATC} --cpp --scoped-enums -o ${DIA_GENERATED_DIR} ${DIA_CHECKPOINT_FBS}
  DEPENDS ${DIA_CHECKPOINT_FBS}
  COMMENT "flatc: dia_checkpoint.fbs -> dia_checkpoint_generated.h"
  VERBATIM)
# A named target so that anything including the generated header (tests crafting raw
# buffers) can order itself after generation.
add_custom_target(dia_checkpoint_schema DEPENDS ${DIA_CHECKPOINT_GENERATED})

# One file per job: checks, bytes out, bytes in, the verified and checksummed frame, files,
# equality; checkpoint.h is the one public header.
add_library(dia_checkpoint STATIC
  checkpoint_validate.cpp
  checkpoint_encode.cpp
  checkpoint_decode.cpp
  checkpoint_seal.cpp
  checkpoint_file.cpp
  checkpoint_equal.cpp
  checkpoint_bf16.cpp
  crc32.cpp
  ${DIA_CHECKPOINT_GENERATED})
add_dependencies(dia_checkpoint dia_checkpoint_schema)
set_target_properties(dia_checkpoint PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
# include/: the load status is dia::Status (runtime/status.h), defined from dia.h's codes.
target_include_directories(dia_checkpoint PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include
                           ${DIA_GENERATED_DIR})
# Header-only use of FlatBuffers: take its include directories, not its library.
target_include_directories(dia_checkpoint SYSTEM PUBLIC
  $<TARGET_PROPERTY:flatbuffers::flatbuffers,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(dia_checkpoint PUBLIC dia_io PRIVATE dia_warnings)

# Random-weight models for tests, benches and the demo. Separate from dia_checkpoint
# because it needs the cosine schedule of dia_runtime, which itself links dia_checkpoint.
add_library(dia_random_model STATIC random_model.cpp)
set_target_properties(dia_random_model PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(dia_random_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_random_model PUBLIC dia_checkpoint dia_runtime PRIVATE dia_warnings)

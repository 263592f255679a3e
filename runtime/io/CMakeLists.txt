# Whole-file reads and atomic writes (file_io.h), shared by the checkpoint reader/writer,
# the trainer's state and text files and the demonstration writer. POSIX only.
add_library(dia_io STATIC file_io.cpp)
set_target_properties(dia_io PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(dia_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_io PRIVATE dia_warnings)

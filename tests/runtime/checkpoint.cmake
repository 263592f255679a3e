# checkpoint suites: format and round trip, bad input, mutation fuzzing, cosine schedule;
# plus the two small tools the Python binding's test uses (and the README may).
add_executable(test_checkpoint
  ${CMAKE_CURRENT_LIST_DIR}/test_checkpoint.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_checkpoint_bad_input.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_checkpoint_schedule.cpp)
add_executable(test_checkpoint_fuzz ${CMAKE_CURRENT_LIST_DIR}/test_checkpoint_fuzz.cpp)
foreach(t test_checkpoint test_checkpoint_fuzz)
  # The tests read raw buffers through the generated accessors too.
  add_dependencies(${t} dia_checkpoint_schema)
  target_link_libraries(${t} PRIVATE dia_checkpoint dia_random_model GTest::gtest_main dia_warnings)
  gtest_discover_tests(${t} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS checkpoint)
endforeach()

find_package(Threads REQUIRED)
# runtime/io: size cap, non-regular files, atomic writes under failures and concurrency.
add_executable(test_file_io ${CMAKE_CURRENT_LIST_DIR}/test_file_io.cpp)
target_link_libraries(test_file_io PRIVATE dia_io GTest::gtest_main Threads::Threads dia_warnings)
gtest_discover_tests(test_file_io DISCOVERY_TIMEOUT 60 PROPERTIES LABELS checkpoint)

add_executable(make_random_checkpoint ${CMAKE_CURRENT_LIST_DIR}/make_random_checkpoint.cpp)
target_link_libraries(make_random_checkpoint PRIVATE dia_random_model dia_warnings)

# The system python (Debian's numpy), not whatever python3 comes first on PATH.
find_program(DIA_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)

# docs/CHECKPOINT.md's "read with only the schema": flatc-generated Python reads a .dia.
# Skips itself when python3-flatbuffers is not installed.
if(DIA_SYSTEM_PYTHON AND NOT DIA_SANITIZE)
  add_test(NAME python_flatbuffers_reader
           COMMAND ${DIA_SYSTEM_PYTHON} -m unittest -v test_python_flatbuffers
           WORKING_DIRECTORY ${CMAKE_CURRENT_LIST_DIR})
  set_tests_properties(python_flatbuffers_reader PROPERTIES
    LABELS "checkpoint;python"
    ENVIRONMENT "FLATC=${FLATC};DIA_FBS=${PROJECT_SOURCE_DIR}/runtime/checkpoint/dia_checkpoint.fbs;DIA_MAKE_CHECKPOINT=$<TARGET_FILE:make_random_checkpoint>;PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${PROJECT_SOURCE_DIR}/bindings/python;$<$<TARGET_EXISTS:dia_shared>:DIA_LIBRARY=$<TARGET_FILE:dia_shared>>")
endif()

# C++ == Python determinism needs libdia.so (bindings/c). The sanitizer tree skips the
# Python tests: an ASan-instrumented libdia cannot be dlopen()ed by an uninstrumented python.
if(TARGET dia_shared)
  add_executable(act_dump ${CMAKE_CURRENT_LIST_DIR}/act_dump.cpp)
  target_link_libraries(act_dump PRIVATE dia_shared dia_warnings)
  target_include_directories(act_dump PRIVATE ${PROJECT_SOURCE_DIR}/include)
  if(NOT DIA_SANITIZE)
    if(DIA_SYSTEM_PYTHON)
      add_test(NAME python_binding
               COMMAND ${DIA_SYSTEM_PYTHON} -m unittest -v test_python_binding
               WORKING_DIRECTORY ${CMAKE_CURRENT_LIST_DIR})
      set_tests_properties(python_binding PROPERTIES
        LABELS "checkpoint;python"
        ENVIRONMENT "DIA_LIBRARY=$<TARGET_FILE:dia_shared>;PYTHONPATH=${PROJECT_SOURCE_DIR}/bindings/python;DIA_ACT_DUMP=$<TARGET_FILE:act_dump>;DIA_MAKE_CHECKPOINT=$<TARGET_FILE:make_random_checkpoint>;PYTHONDONTWRITEBYTECODE=1")
    endif()
  endif()
endif()

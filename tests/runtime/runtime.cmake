# runtime suites: kernels and sampler parity, determinism, the C ABI (bad input, C99 use,
# exported symbols) and the allocation-free act paths. All run again in the ASan+UBSan
# tree (scripts/test.sh).

find_package(Threads REQUIRED)

# Writes a random Avoid-shaped checkpoint for the C test program (ctest fixture).
add_executable(dia_test_runtime_make_checkpoint test_runtime_make_checkpoint.cpp)
target_link_libraries(dia_test_runtime_make_checkpoint PRIVATE dia_random_model dia_checkpoint dia_warnings)
set(DIA_TEST_CKPT ${CMAKE_CURRENT_BINARY_DIR}/runtime_test_random.dia)
add_test(NAME runtime_make_checkpoint COMMAND dia_test_runtime_make_checkpoint ${DIA_TEST_CKPT})
set_tests_properties(runtime_make_checkpoint PROPERTIES FIXTURES_SETUP runtime_ckpt)

# C++ suites on the runtime API.
add_executable(dia_runtime_tests test_runtime_parity.cpp test_runtime_determinism.cpp)
target_link_libraries(dia_runtime_tests PRIVATE dia_runtime dia_random_model GTest::gtest_main
                      Threads::Threads dia_warnings)
gtest_discover_tests(dia_runtime_tests TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 60)

# Run-time ISA dispatch (issue 13 item 1): every kernel path this CPU runs equals the
# generic path bit for bit; DIA_ISA forces a path or fails the load cleanly.
add_executable(dia_runtime_isa_tests test_runtime_isa.cpp)
target_link_libraries(dia_runtime_isa_tests PRIVATE dia_runtime dia_random_model GTest::gtest_main
                      dia_warnings)
gtest_discover_tests(dia_runtime_isa_tests TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 60)
# The per-ISA kernel objects define no weak function (nm type W, or an ifunc): an inline
# function compiled there with AVX-512 flags could otherwise be the copy the linker keeps
# for every caller (runtime/kernel_set.h). Weak data (V: e.g. the type_info UBSan emits) is
# no code and is allowed.
add_test(NAME runtime.isa_objects_have_no_weak_symbols
  COMMAND sh -c "out=$(nm -A --defined-only \"$1\" 2>&1) || { echo \"$out\"; exit 1; }; echo \"$out\" | grep -q 'kernels_avx512.cpp.o:.*kAvx512Kernels' || { echo 'kAvx512Kernels not found'; exit 1; }; weak=$(echo \"$out\" | grep -E 'kernels_(avx512|avx512bf16|avx2|generic)\\.cpp\\.o:' | awk '$2 ~ /^[Wi]$/'); [ -z \"$weak\" ] || { echo \"$weak\"; exit 1; }"
          sh $<TARGET_FILE:dia_runtime>)

# The C ABI through the real libdia.so: bad input, info, versions, load from file/buffer.
# The anytime act (begin/step/end) is tested through the same library (issue 13 item 4), and
# DIA_ISA / dia_policy_isa (item 1).
add_executable(dia_runtime_c_abi_tests test_runtime_c_abi.cpp test_runtime_anytime.cpp
                                       test_runtime_isa_c_abi.cpp)
target_link_libraries(dia_runtime_c_abi_tests PRIVATE dia_shared dia_random_model GTest::gtest_main
                      dia_warnings)
target_include_directories(dia_runtime_c_abi_tests PRIVATE ${PROJECT_SOURCE_DIR}/include)
gtest_discover_tests(dia_runtime_c_abi_tests TEST_PREFIX "runtime.c_abi." DISCOVERY_TIMEOUT 60)

# issue 12's runtime reproducers: non-finite guard, FIFO/oversized files, future params.
add_executable(dia_runtime_reliability_tests test_reliability.cpp)
target_link_libraries(dia_runtime_reliability_tests PRIVATE dia_shared dia_random_model
                      GTest::gtest_main dia_warnings)
target_include_directories(dia_runtime_reliability_tests PRIVATE ${PROJECT_SOURCE_DIR}/include)
gtest_discover_tests(dia_runtime_reliability_tests TEST_PREFIX "runtime.reliability." DISCOVERY_TIMEOUT 60)

# Zero allocations on the act paths: the ABI linked statically so the counting hooks see
# every allocation the runtime makes (its own binary, no interposition questions).
add_executable(dia_runtime_noalloc_tests test_runtime_noalloc.cpp $<TARGET_OBJECTS:dia_c_abi>)
target_link_libraries(dia_runtime_noalloc_tests PRIVATE dia_runtime dia_random_model GTest::gtest
                      dia_warnings)
target_include_directories(dia_runtime_noalloc_tests PRIVATE ${PROJECT_SOURCE_DIR}/include)
add_test(NAME runtime.noalloc COMMAND dia_runtime_noalloc_tests)

# The batch split (dia_session_params.threads, issue 13 item 2): bit-identical to one
# thread, params layouts, workers started and joined. The ABI linked statically so the C++
# Session is reachable from the same binary. TIMEOUT: a hung worker hand-off fails fast.
add_executable(dia_runtime_batch_threads_tests test_runtime_batch_threads.cpp $<TARGET_OBJECTS:dia_c_abi>)
target_link_libraries(dia_runtime_batch_threads_tests PRIVATE dia_runtime dia_random_model GTest::gtest_main
                      dia_warnings)
target_include_directories(dia_runtime_batch_threads_tests PRIVATE ${PROJECT_SOURCE_DIR}/include)
gtest_discover_tests(dia_runtime_batch_threads_tests TEST_PREFIX "runtime.batch_threads." DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 60)

# bf16 weights (issue 13 item 3): rounding, each path's identity, determinism, closeness to
# float32, the converted checkpoint, the params layouts, bad files. The ABI linked
# statically (as above) so one binary reaches the kernels, the Session and dia.h.
add_executable(dia_runtime_bf16_tests test_runtime_bf16.cpp $<TARGET_OBJECTS:dia_c_abi>)
target_link_libraries(dia_runtime_bf16_tests PRIVATE dia_runtime dia_random_model GTest::gtest_main
                      dia_warnings)
target_include_directories(dia_runtime_bf16_tests PRIVATE ${PROJECT_SOURCE_DIR}/include)
gtest_discover_tests(dia_runtime_bf16_tests TEST_PREFIX "runtime.bf16." DISCOVERY_TIMEOUT 60)

# dia_convert (runtime/tools): bf16 out and float32 back, byte-identical to a second
# conversion; bad arguments exit 2, a missing or non-.dia input exits 1 and writes nothing.
add_test(NAME runtime.bf16.dia_convert_cli
  COMMAND sh -c "set -e; d=$(mktemp -d); trap 'rm -rf $d' EXIT; \
    \"$1\" --weights bf16 \"$2\" $d/b.dia; \"$1\" --weights fp32 $d/b.dia $d/f.dia; \
    \"$1\" --weights bf16 $d/f.dia $d/b2.dia; cmp $d/b.dia $d/b2.dia; \
    ! cmp -s \"$2\" $d/b.dia; \
    rc=0; \"$1\" --weights fp16 \"$2\" $d/x.dia || rc=$?; [ $rc = 2 ]; \
    rc=0; \"$1\" --weights bf16 $d/none.dia $d/x.dia || rc=$?; [ $rc = 1 ]; \
    echo junk > $d/j.dia; rc=0; \"$1\" --weights bf16 $d/j.dia $d/x.dia || rc=$?; [ $rc = 1 ]; \
    [ ! -e $d/x.dia ]"
  sh $<TARGET_FILE:dia_convert> ${DIA_TEST_CKPT})
set_tests_properties(runtime.bf16.dia_convert_cli PROPERTIES FIXTURES_REQUIRED runtime_ckpt)

# include/dia.h as strict C99, used by a C program linked to libdia.so.
add_executable(dia_test_c_api test_c_api.c)
set_source_files_properties(test_c_api.c PROPERTIES COMPILE_OPTIONS "-std=c99;-Wall;-Wextra;-Werror;-pedantic")
target_include_directories(dia_test_c_api PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(dia_test_c_api PRIVATE dia_shared m)
if(DIA_SANITIZE)
  target_link_options(dia_test_c_api PRIVATE -fsanitize=address,undefined)
endif()
add_test(NAME runtime.c_api_c99 COMMAND dia_test_c_api ${DIA_TEST_CKPT})
set_tests_properties(runtime.c_api_c99 PROPERTIES FIXTURES_REQUIRED runtime_ckpt)

# dia.h also compiles as C++ (the c_abi tests include it from C++); and libdia.so exports
# nothing but dia_ symbols.
add_test(NAME runtime.exports_only_dia_symbols
  COMMAND sh -c "syms=$(nm -D --defined-only \"$1\" | awk '$2 != \"A\" { sub(/@.*/, \"\", $3); print $3 }'); echo \"$syms\" | grep -v '^dia_' | grep . && exit 1; echo \"$syms\" | grep -qx dia_policy_act"
          sh $<TARGET_FILE:dia_shared>)

# The training C ABI (include/dia_train.h, libdia_train.so): its contract on a toy C
# environment, and the parity of a C program driving Avoid through it with `dia finetune`.
add_executable(make_toy_policy make_toy_policy.cpp)
target_link_libraries(make_toy_policy PRIVATE dia_random_model dia_warnings)

# Compiled as C99: the header must be plain C.
add_executable(test_train_abi test_train_abi.c)
target_link_libraries(test_train_abi PRIVATE dia_train_shared dia_shared m)
target_compile_options(test_train_abi PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)
add_executable(parity_avoid parity_avoid.c)
target_link_libraries(parity_avoid PRIVATE dia_train_shared dia_shared)
target_compile_options(parity_avoid PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)

add_test(NAME train_abi.Contract
         COMMAND bash -c "set -e; d=$(mktemp -d); trap 'rm -rf $d' EXIT; \
                 $<TARGET_FILE:make_toy_policy> $d/toy.dia; $<TARGET_FILE:test_train_abi> $d/toy.dia $d")
set_tests_properties(train_abi.Contract PROPERTIES TIMEOUT 300)
foreach(variant reset noreset)
  add_test(NAME train_abi.ParityWithCli_${variant}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/parity_cli.sh $<TARGET_FILE:dia> $<TARGET_FILE:parity_avoid>
                   $<TARGET_FILE:make_toy_policy> ${CMAKE_CURRENT_SOURCE_DIR}/toy_avoid.yaml ${variant})
  set_tests_properties(train_abi.ParityWithCli_${variant} PROPERTIES TIMEOUT 300)
endforeach()

# dia.Trainer and the numpy example (examples/train_python), at toy size.
# Debian's python3 and numpy (tests/runtime/checkpoint.cmake finds DIA_SYSTEM_PYTHON).
if(DIA_SYSTEM_PYTHON)
  add_test(NAME train_abi.PythonTrainer
           COMMAND ${DIA_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_python_trainer.py)
  set_tests_properties(train_abi.PythonTrainer PROPERTIES TIMEOUT 300 ENVIRONMENT
    "PYTHONPATH=${DIA_PYTHON_DIR};PYTHONDONTWRITEBYTECODE=1;DIA_LIBRARY=$<TARGET_FILE:dia_shared>;DIA_TRAIN_LIBRARY=$<TARGET_FILE:dia_train_shared>;DIA_MAKE_TOY_POLICY=$<TARGET_FILE:make_toy_policy>")
endif()

# dia.Trainer from the source tree with only PYTHONPATH set: the module finds both libraries
# itself (the tests above name them in DIA_LIBRARY / DIA_TRAIN_LIBRARY).
if(DIA_SYSTEM_PYTHON)
  add_test(NAME train_abi.PythonFromSourceTree
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python_from_source.sh ${DIA_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR} $<TARGET_FILE:make_toy_policy>)
  set_tests_properties(train_abi.PythonFromSourceTree PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# The examples (examples/train_c, examples/train_python), built and run at toy size.
add_executable(train_point ${PROJECT_SOURCE_DIR}/examples/train_c/train_point.c)
target_link_libraries(train_point PRIVATE dia_train_shared dia_shared m)
target_compile_options(train_point PRIVATE -std=c99 -Wall -Wextra -Werror -pedantic)
add_test(NAME train_abi.ExampleC
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/examples.sh c $<TARGET_FILE:make_toy_policy>
                 $<TARGET_FILE:train_point> ${PROJECT_SOURCE_DIR})
set_tests_properties(train_abi.ExampleC PROPERTIES TIMEOUT 300)
if(DIA_SYSTEM_PYTHON)
  add_test(NAME train_abi.ExamplePython
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/examples.sh python $<TARGET_FILE:make_toy_policy>
                   ${DIA_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR})
  set_tests_properties(train_abi.ExamplePython PROPERTIES TIMEOUT 300 ENVIRONMENT
    "PYTHONPATH=${DIA_PYTHON_DIR};PYTHONDONTWRITEBYTECODE=1;DIA_LIBRARY=$<TARGET_FILE:dia_shared>;DIA_TRAIN_LIBRARY=$<TARGET_FILE:dia_train_shared>")
endif()

# libdia_train.so exports the training ABI only, and libdia.so stays free of the trainer
# (no MuJoCo, yaml-cpp or libdia_train among its dependencies).
add_test(NAME train_abi.ExportsOnlyTrainAbi
  COMMAND sh -c "syms=$(nm -D --defined-only \"$1\" | awk '$2 != \"A\" { sub(/@.*/, \"\", $3); print $3 }'); echo \"$syms\" | grep -v '^dia_trainer_\\|^dia_task_env_' | grep . && exit 1; echo \"$syms\" | grep -qx dia_trainer_update && ! readelf -d \"$2\" | grep -E 'NEEDED.*(mujoco|yaml|dia_train)'"
          sh $<TARGET_FILE:dia_train_shared> $<TARGET_FILE:dia_shared>)

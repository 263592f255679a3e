# The same program as the Makefile here, through dia's CMake package:
#   cmake -S examples/train_c -B build-train-c -DCMAKE_PREFIX_PATH=<dia prefix>
#   cmake --build build-train-c
#   build-train-c/train_point examples/train_c/point.yaml BASE.dia out.dia [RUN_DIR]
cmake_minimum_required(VERSION 3.16)
project(dia_train_c_example LANGUAGES C)

# COMPONENTS train: the prefix must have been installed with the trainer (dia::dia_train).
find_package(dia 0.1 REQUIRED COMPONENTS train)

add_executable(train_point train_point.c)
set_target_properties(train_point PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(train_point PRIVATE -Wall -Wextra -Werror -pedantic)
# dia::dia_train brings include/dia_train.h, libdia_train.so and, through it, dia::dia.
target_link_libraries(train_point PRIVATE dia::dia_train m)

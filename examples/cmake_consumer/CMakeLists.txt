# A downstream C++ program that uses an installed dia through its CMake package:
#   cmake -S examples/cmake_consumer -B build-consumer -DCMAKE_PREFIX_PATH=<dia prefix>
#   cmake --build build-consumer && build-consumer/dia_act_cpp policy.dia
cmake_minimum_required(VERSION 3.16)
project(dia_cmake_consumer LANGUAGES CXX)

find_package(dia 0.1 REQUIRED)  # lib/cmake/dia/diaConfig.cmake under the prefix

add_executable(dia_act_cpp act.cpp)
target_compile_features(dia_act_cpp PRIVATE cxx_std_17)
target_link_libraries(dia_act_cpp PRIVATE dia::dia)  # include path and libdia.so

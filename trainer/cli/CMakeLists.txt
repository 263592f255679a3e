add_executable(dia
  main.cpp
  usage_errors.cpp
  numeric_options.cpp
  output_path.cpp
  cmd_demo.cpp
  cmd_pretrain.cpp
  cmd_demos.cpp
  cmd_plot_paths.cpp
  cmd_plot_flow.cpp
  kitchen_flow.cpp
  cmd_finetune.cpp
  cmd_eval.cpp
  cmd_convert.cpp
  cmd_probe.cpp
  cmd_gradients.cpp
  cmd_import_d3il.cpp
  cmd_import_dppo.cpp
  python_tool.cpp
)
target_link_libraries(dia PRIVATE dia_trainer CLI11::CLI11 dia_warnings)
# `dia demo` loads its checkpoint through the C ABI, as a controller would (issue 2).
target_link_libraries(dia PRIVATE dia_shared dia_random_model)
# `dia demos` and `dia plot-paths` use the MuJoCo tasks (models/, issue 4).
target_link_libraries(dia PRIVATE dia_models)
# `dia finetune`, `dia eval` and `dia probe` (issue 5).
if(TARGET dia_finetune)
  target_link_libraries(dia PRIVATE dia_finetune)
endif()

# `dia demo` carries its configs (configs/demo/*.yaml) so it runs from any directory.
set(_demo_cfg ${CMAKE_CURRENT_BINARY_DIR}/demo_configs.cpp)
add_custom_command(OUTPUT ${_demo_cfg}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_demo_cfg}
          -DFT=${PROJECT_SOURCE_DIR}/configs/demo/ft_dia.yaml
          -DPRE=${PROJECT_SOURCE_DIR}/configs/demo/pretrain.yaml
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_demo_configs.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/configs/demo/ft_dia.yaml ${PROJECT_SOURCE_DIR}/configs/demo/pretrain.yaml
          ${CMAKE_CURRENT_SOURCE_DIR}/embed_demo_configs.cmake
  COMMENT "Embedding configs/demo")
target_sources(dia PRIVATE ${_demo_cfg})

# `dia import-d3il` carries scripts/import_d3il.py and runs it with the system python3
# (Debian's numpy reads the pickles' arrays), not whatever python3 is first on PATH.
find_program(DIA_IMPORT_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT DIA_IMPORT_PYTHON)
  set(DIA_IMPORT_PYTHON python3)
endif()
target_compile_definitions(dia PRIVATE DIA_PYTHON="${DIA_IMPORT_PYTHON}")
# Compiles scripts/NAME.py into the program as the string dia::cli::embedded::SYMBOL.
function(dia_embed_script name symbol)
  set(_out ${CMAKE_CURRENT_BINARY_DIR}/${name}_py.cpp)
  add_custom_command(OUTPUT ${_out}
    COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/scripts/${name}.py -DOUT=${_out}
            -DSYMBOL=${symbol} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake
    DEPENDS ${PROJECT_SOURCE_DIR}/scripts/${name}.py ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake
    COMMENT "Embedding scripts/${name}.py")
  target_sources(dia PRIVATE ${_out})
endfunction()
dia_embed_script(import_d3il kImportD3ilPy)
# `dia import-dppo` carries scripts/import_dppo.py the same way; it needs Debian's
# python3-torch and python3-yaml at run time (docs/IMPORT_DPPO.md), never at build time.
dia_embed_script(import_dppo kImportDppoPy)

# Writes the demo's two YAML configs into a C++ source as string constants (build time):
# cmake -DOUT=.. -DFT=ft_dia.yaml -DPRE=pretrain.yaml -P this.
file(READ "${FT}" ft)
file(READ "${PRE}" pre)
foreach(text IN ITEMS "${ft}" "${pre}")
  string(FIND "${text}" ")dia_yaml\"" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "a demo config contains the raw-string delimiter")
  endif()
endforeach()
file(WRITE "${OUT}.tmp"
  "// Generated from configs/demo/ by trainer/cli/embed_demo_configs.cmake; edit the YAML.\n"
  "namespace dia::cli::embedded {\n"
  "extern const char* const kDemoFinetuneYaml;\n"
  "extern const char* const kDemoPretrainYaml;\n"
  "const char* const kDemoFinetuneYaml = R\"dia_yaml(${ft})dia_yaml\";\n"
  "const char* const kDemoPretrainYaml = R\"dia_yaml(${pre})dia_yaml\";\n"
  "}  // namespace dia::cli::embedded\n")
file(RENAME "${OUT}.tmp" "${OUT}")

# Writes a script (scripts/import_d3il.py) into a C++ source as one string constant, so
# the dia program carries it and runs from any directory (build time):
# cmake -DIN=.. -DOUT=.. -DSYMBOL=.. -P this.
file(READ "${IN}" content)
string(FIND "${content}" ")dia_script\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${IN} contains the raw-string delimiter")
endif()
file(WRITE "${OUT}.tmp"
  "// Generated from ${IN} by trainer/cli/embed_script.cmake; edit the script instead.\n"
  "namespace dia::cli::embedded {\n"
  "extern const char* const ${SYMBOL};\n"
  "const char* const ${SYMBOL} = R\"dia_script(${content})dia_script\";\n"
  "}  // namespace dia::cli::embedded\n")
file(RENAME "${OUT}.tmp" "${OUT}")

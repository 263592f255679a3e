# Turns a text file (an MJCF scene) into a C++ source with one string constant, so the
# dia program carries its scenes and runs from any directory. The .xml stays the
# readable source. Invoked at build time: cmake -DIN=.. -DOUT=.. -DSYMBOL=.. -P this.
file(READ "${IN}" content)
string(FIND "${content}" ")dia_mjcf\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${IN} contains the raw-string delimiter")
endif()
file(WRITE "${OUT}.tmp"
  "// Generated from ${IN} by models/embed_text.cmake; edit the .xml instead.\n"
  "namespace dia::models::scenes {\n"
  "extern const char* const ${SYMBOL};\n"
  "const char* const ${SYMBOL} = R\"dia_mjcf(${content})dia_mjcf\";\n"
  "}  // namespace dia::models::scenes\n")
file(RENAME "${OUT}.tmp" "${OUT}")

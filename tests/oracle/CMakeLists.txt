# The authors' DIA update recomputed by an independent numpy implementation from a run's
# dump (docs/FINETUNE.md, "The update's dump").
find_program(DIA_ORACLE_PY3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)  # Debian's, with python3-numpy
if(DIA_ORACLE_PY3 AND TARGET dia)
  add_test(NAME finetune.AuthorsUpdateMatchesNumpyOracle
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/oracle.sh ${DIA_ORACLE_PY3} $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(finetune.AuthorsUpdateMatchesNumpyOracle PROPERTIES TIMEOUT 600
                       ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
endif()

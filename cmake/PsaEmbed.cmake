# psa_embed_text(TARGET <target> NAME <symbol> FILE <path>)
# Turns a text data file (YAML tables, learning maps) into a C++ string constant compiled into <target>,
# so the tools stay relocatable while the data keeps living in an editable file.
function(psa_embed_text)
  cmake_parse_arguments(E "" "TARGET;NAME;FILE" "" ${ARGN})
  get_filename_component(abs ${E_FILE} ABSOLUTE)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/embedded_${E_NAME}.cpp)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${abs} -DOUT=${out} -DNAME=${E_NAME}
            -P ${PROJECT_SOURCE_DIR}/cmake/PsaEmbedScript.cmake
    DEPENDS ${abs} ${PROJECT_SOURCE_DIR}/cmake/PsaEmbedScript.cmake
    COMMENT "Embedding ${E_FILE}")
  target_sources(${E_TARGET} PRIVATE ${out})
endfunction()

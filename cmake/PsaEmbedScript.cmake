# Called by psa_embed_text at build time: writes the bytes of IN as a char array named NAME.
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR bytes "${n} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
file(WRITE ${OUT}
  "// Generated from ${IN}; do not edit.\n#include <cstddef>\n#include <string_view>\n"
  "namespace psa::embedded {\nstatic const char ${NAME}_bytes[] = {${body} 0};\n"
  "extern const std::string_view ${NAME}(${NAME}_bytes, ${bytes});\n}\n")

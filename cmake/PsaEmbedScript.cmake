# Called by psa_embed_text at build time: writes the bytes of IN as an array named NAME.
# unsigned char, because UTF-8 text has bytes above 127 that would narrow into a signed char.
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR bytes "${n} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
file(WRITE ${OUT}
  "// Generated from ${IN}; do not edit.\n#include <cstddef>\n#include <string_view>\n"
  "namespace psa::embedded {\nstatic const unsigned char ${NAME}_bytes[] = {${body} 0};\n"
  "extern const std::string_view ${NAME}(reinterpret_cast<const char*>(${NAME}_bytes), ${bytes});\n}\n")

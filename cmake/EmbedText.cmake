# cmake -DIN=<file> -DOUT=<header> -DNAME=<identifier> -P EmbedText.cmake
# Writes the file's bytes as a constexpr array and a std::string_view over
# it, so a program serves the file without reading the disk at run time.
file(READ "${IN}" hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," bytes "${hex}")
file(WRITE "${OUT}.tmp" "// Generated from ${IN} by cmake/EmbedText.cmake; do not edit.\n#pragma once\n#include <string_view>\ninline constexpr char ${NAME}_bytes[] = {${bytes}};\ninline constexpr std::string_view ${NAME}(${NAME}_bytes, sizeof(${NAME}_bytes));\n")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")

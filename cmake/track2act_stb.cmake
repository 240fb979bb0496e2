# Debian's libstb-dev ships headers under <stb/...> and a static libstb.a with the implementations,
# described by pkg-config only. This wraps it as the imported target track2act::stb.
if(NOT TARGET track2act::stb)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(T2A_STB REQUIRED IMPORTED_TARGET GLOBAL stb)
  add_library(track2act::stb ALIAS PkgConfig::T2A_STB)
endif()

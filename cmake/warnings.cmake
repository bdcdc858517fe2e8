# Project-wide warning and sanitizer flags, applied per target with cell_target_defaults().
function(cell_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
    -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual)
  if(CELL_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

if(CELL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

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

# ThreadSanitizer (its own build tree, e.g. build-tsan; it cannot be combined with ASan).
option(CELL_TSAN "Build with ThreadSanitizer" OFF)
if(CELL_TSAN)
  if(CELL_SANITIZE)
    message(FATAL_ERROR "CELL_TSAN and CELL_SANITIZE cannot be combined: use two build trees")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

cmake_minimum_required(VERSION 3.25)
project(cell VERSION 0.1.0 LANGUAGES CXX)

# One top-level folder = one library = one layer; includes point down only.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(CELL_WERROR "Treat warnings as errors" ON)
option(CELL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CELL_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
# The sanitizer trees run tests only; building the benchmarks there costs CI minutes for nothing.
option(CELL_BENCH "Build the benchmarks under bench/" ON)

include(cmake/warnings.cmake)

find_package(PkgConfig REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(doctest REQUIRED)
find_package(nlohmann_json REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
# The operator's screen and the plant's view (cell/services: cell_plant).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

enable_testing()

add_subdirectory(plc_io)
add_subdirectory(calibration)
add_subdirectory(recipes)
add_subdirectory(cell)
add_subdirectory(tests)
if(CELL_BENCH)
  add_subdirectory(bench)
endif()

# Installation and the .deb (`cpack -G DEB` in the build folder; docs/install.md): the cell in
# /usr/bin, the shipped recipes, the service unit, its line file as /etc/cell/line.yaml (a
# conffile), and a postinst that makes the cell's user and starts the simulated line as a service.
include(GNUInstallDirs)
# `cpack` installs what is built (the cell), without building every test and benchmark first.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY TRUE)
install(TARGETS cell RUNTIME DESTINATION bin)
install(DIRECTORY recipes/products/ DESTINATION share/cell/recipes)
install(FILES packaging/cell.service DESTINATION lib/systemd/system)
install(FILES packaging/line.yaml DESTINATION /etc/cell)
install(FILES README.md docs/line.md docs/hmi.md docs/mqtt.md docs/install.md DESTINATION share/doc/cell)
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME cell)
set(CPACK_PACKAGE_CONTACT "the cell's maintainers")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Controller of a conveyor sorting cell: camera, inspection, reject arm, PLC over Modbus TCP")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, systemd")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${PROJECT_SOURCE_DIR}/packaging/postinst ${PROJECT_SOURCE_DIR}/packaging/prerm
  ${PROJECT_SOURCE_DIR}/packaging/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)

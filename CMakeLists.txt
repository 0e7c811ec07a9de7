cmake_minimum_required(VERSION 3.18)
project(psa_ssl VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # CGAL prints a performance warning for Debug builds, and the benchmarks need -O2 anyway.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PSA_BUILD_TESTS "Build the GoogleTest suites" ON)
option(PSA_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
# The GPU-machine build (docs/gpu.md): common, data, augment and the trainer with their tests, against the
# libtorch that Torch_DIR names, without PCL, CGAL or OpenCV. Off: the full build, unchanged.
option(PSA_TRAINER_ONLY "Build only common, data, augment and the trainer (no PCL/CGAL/OpenCV)" OFF)

add_compile_options(-Wall -Wextra)
if(PSA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(PsaEmbed)
include(PsaInstall)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
if(NOT PSA_TRAINER_ONLY)
# PCL 1.13's segmentation component needs features, which needs 2d, which optionally finds VTK 9.1, whose VTK::mpi
# then fails to configure without MPI::MPI_C: with VTK disabled none of that is pulled in.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK TRUE)
find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search)
# CGAL adds -frounding-math to its users: link it PRIVATE to the box-fitting code only.
find_package(CGAL 5.5 REQUIRED)
include(PsaOpenCV)  # -> psa::opencv
endif()

# The project's version and git revision go into every cache header and --version.
set(PSA_VERSION ${PROJECT_VERSION})
# Every tool and test binary lands in <build>/bin, so scripts and end-to-end tests find them in one place.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

add_subdirectory(common)
add_subdirectory(data)
if(NOT PSA_TRAINER_ONLY)
  add_subdirectory(preprocess)
endif()
add_subdirectory(augment)

option(PSA_BUILD_TRAINER "Build the libtorch trainer" ON)
if(PSA_BUILD_TRAINER OR PSA_TRAINER_ONLY)
  find_package(Torch REQUIRED)
  add_subdirectory(trainer)
endif()

# The installed package (cmake --install BUILD --prefix DIR): libraries, headers, tools and psa-sslConfig.cmake.
include(CMakePackageConfigHelpers)
if(PSA_TRAINER_ONLY)
  set(PSA_SSL_WITH_PREPROCESS OFF)
else()
  set(PSA_SSL_WITH_PREPROCESS ON)
endif()
if(TARGET psa_trainer)
  set(PSA_SSL_WITH_TRAINER ON)
else()
  set(PSA_SSL_WITH_TRAINER OFF)
endif()
set(PSA_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/psa-ssl)
install(EXPORT psa-ssl-targets NAMESPACE psa:: FILE psa-sslTargets.cmake DESTINATION ${PSA_PACKAGE_DIR})
configure_package_config_file(cmake/psa-sslConfig.cmake.in ${PROJECT_BINARY_DIR}/psa-sslConfig.cmake INSTALL_DESTINATION ${PSA_PACKAGE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/psa-sslConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/psa-sslConfig.cmake ${PROJECT_BINARY_DIR}/psa-sslConfigVersion.cmake cmake/PsaOpenCV.cmake
        DESTINATION ${PSA_PACKAGE_DIR})

if(PSA_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

configure_file(include/psa/common/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/psa/common/version.hpp @ONLY)

add_library(psa_common STATIC
  src/atomic_file.cpp
  src/box3d.cpp
  src/box_nms.cpp
  src/box_overlap.cpp
  src/cli.cpp
  src/config.cpp
  src/error.cpp
  src/hash.cpp
  src/log.cpp
  src/memory.cpp
  src/point_cloud.cpp
  src/progress.cpp
  src/stale_temporaries.cpp
  # Binary per-frame caches (cluster and box caches) live in common/ so every stage shares one format.
  src/cache/box_cache.cpp
  src/cache/cache_file.cpp
  src/cache/cache_header.cpp
  src/cache/cluster_cache.cpp
  src/cache/freshness.cpp
  src/cache/header_codec.cpp
  src/cache/labels_i32.cpp
)
psa_public_headers(psa_common ${CMAKE_CURRENT_SOURCE_DIR}/include)
psa_public_headers(psa_common ${CMAKE_CURRENT_BINARY_DIR}/generated)  # version.hpp
psa_install_libraries(psa_common)
target_link_libraries(psa_common
  PUBLIC CLI11::CLI11 Threads::Threads
  PRIVATE yaml-cpp PkgConfig::XXHASH)

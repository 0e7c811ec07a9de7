# psa_data: dataset readers/writers, dataset discovery, learning maps.
file(GLOB PSA_DATA_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(psa_data STATIC ${PSA_DATA_SOURCES})
target_include_directories(psa_data PUBLIC include)
target_link_libraries(psa_data PUBLIC psa_common)

# Data tables live in editable files and are compiled in, so the tools stay relocatable.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sensors/sensors.yaml)
  psa_embed_text(TARGET psa_data NAME sensors_yaml FILE sensors/sensors.yaml)
endif()

# The synthetic LiDAR generator (psa-synth) is its own library on top of psa_data.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/synth/CMakeLists.txt)
  add_subdirectory(synth)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/CMakeLists.txt)
  add_subdirectory(tools)
endif()
